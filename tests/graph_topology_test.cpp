#include "graph/topology.hpp"

#include <gtest/gtest.h>

#include <unistd.h>
#include "support/test_support.hpp"

#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace fs = std::filesystem;
using depaint::graph::Graph;
using Edges = std::vector<std::pair<int, int>>;

namespace {

// Expects `fn` to throw E with a message containing every part.
using depaint::testing::expect_throw_with;

using TempDir = depaint::testing::FileFixture;

void expect_consistent(const Graph& g) {
  ASSERT_EQ(g.neighbours.size(), static_cast<std::size_t>(g.num_nodes));
  std::size_t degree_sum = 0;
  for (int i = 0; i < g.num_nodes; ++i) {
    degree_sum += g.neighbours[i].size();
    EXPECT_TRUE(std::is_sorted(g.neighbours[i].begin(), g.neighbours[i].end()));
    for (int j : g.neighbours[i]) EXPECT_TRUE(g.has_edge(j, i));
  }
  EXPECT_EQ(degree_sum, 2 * g.edges.size());
  EXPECT_TRUE(std::is_sorted(g.edges.begin(), g.edges.end()));
  for (const auto& [a, b] : g.edges) EXPECT_LT(a, b);
}

}  // namespace

TEST(Topology, EveryNamedTopologyWithTwoAgentsIsTheSingleEdge) {
  for (const char* name : {"ring", "dense", "bipartite"}) {
    const Graph g = depaint::graph::named_topology(name, 2);
    EXPECT_EQ(g.num_nodes, 2) << name;
    EXPECT_EQ(g.edges, (Edges{{0, 1}})) << name;
    EXPECT_EQ(g.degree(0), 1) << name;
    EXPECT_EQ(g.degree(1), 1) << name;
  }
}

TEST(Topology, EveryNamedTopologyWithOneAgentIsTheLoneNode) {
  for (const char* name : {"ring", "dense", "bipartite"}) {
    const Graph g = depaint::graph::named_topology(name, 1);
    EXPECT_EQ(g.num_nodes, 1) << name;
    EXPECT_TRUE(g.edges.empty()) << name;
    ASSERT_EQ(g.neighbours.size(), 1u) << name;
    EXPECT_EQ(g.degree(0), 0) << name;
    EXPECT_FALSE(g.has_edge(0, 0)) << name;
  }
}

TEST(Topology, RingDegreesAndEdges) {
  EXPECT_EQ(depaint::graph::ring(3).edges, (Edges{{0, 1}, {0, 2}, {1, 2}}));
  EXPECT_EQ(depaint::graph::ring(5).edges, (Edges{{0, 1}, {0, 4}, {1, 2}, {2, 3}, {3, 4}}));
  for (int n = 3; n <= 6; ++n) {
    const Graph g = depaint::graph::ring(n);
    expect_consistent(g);
    EXPECT_EQ(g.edges.size(), static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) {
      EXPECT_EQ(g.degree(i), 2) << "n=" << n << " i=" << i;
      EXPECT_TRUE(g.has_edge(i, (i + 1) % n));
      EXPECT_TRUE(g.has_edge((i + 1) % n, i));
    }
  }
  EXPECT_EQ(depaint::graph::ring(6).neighbours[0], (std::vector<int>{1, 5}));
  EXPECT_FALSE(depaint::graph::ring(6).has_edge(0, 3));
}

TEST(Topology, DenseDegreesAndEdges) {
  for (int n = 2; n <= 6; ++n) {
    const Graph g = depaint::graph::dense(n);
    expect_consistent(g);
    EXPECT_EQ(g.edges.size(), static_cast<std::size_t>(n * (n - 1) / 2));
    for (int i = 0; i < n; ++i) {
      EXPECT_EQ(g.degree(i), n - 1);
      for (int j = 0; j < n; ++j) EXPECT_EQ(g.has_edge(i, j), i != j);
    }
  }
}

TEST(Topology, BipartiteDegreesAndEdges) {
  EXPECT_EQ(depaint::graph::bipartite(3).edges, (Edges{{0, 1}, {0, 2}}));
  EXPECT_EQ(depaint::graph::bipartite(5).edges, (Edges{{0, 3}, {0, 4}, {1, 3}, {1, 4}, {2, 3}, {2, 4}}));
  for (int n = 3; n <= 6; ++n) {
    const Graph g = depaint::graph::bipartite(n);
    expect_consistent(g);
    EXPECT_EQ(g.edges.size(), static_cast<std::size_t>(2 * (n - 2)));
    for (int i = 0; i < n - 2; ++i) {
      EXPECT_EQ(g.degree(i), 2);
      EXPECT_EQ(g.neighbours[i], (std::vector<int>{n - 2, n - 1}));
      for (int j = 0; j < n - 2; ++j) EXPECT_FALSE(g.has_edge(i, j));
    }
    EXPECT_EQ(g.degree(n - 2), n - 2);
    EXPECT_EQ(g.degree(n - 1), n - 2);
    EXPECT_FALSE(g.has_edge(n - 2, n - 1));
  }
}

// A team of one (a lone predator against scripted prey) is a graph: one node, no edges.
TEST(Topology, FewerThanOneAgentIsRejected) {
  for (int n : {0, -3}) {
    for (const char* name : {"ring", "dense", "bipartite"}) {
      expect_throw_with<std::invalid_argument>([&] { depaint::graph::named_topology(name, n); },
                                               {"agents", "at least 1", std::to_string(n)});
    }
  }
}

TEST(Topology, UnknownNameIsRejected) {
  expect_throw_with<std::invalid_argument>([] { depaint::graph::named_topology("star", 4); },
                                           {"star", "ring", "dense", "bipartite"});
}

TEST(Graph, FromEdgesNormalisesAndSorts) {
  const Graph g = Graph::from_edges(4, {{3, 2}, {1, 0}, {0, 3}});
  EXPECT_EQ(g.edges, (Edges{{0, 1}, {0, 3}, {2, 3}}));
  EXPECT_EQ(g.neighbours[0], (std::vector<int>{1, 3}));
  EXPECT_EQ(g.neighbours[3], (std::vector<int>{0, 2}));
  EXPECT_FALSE(g.has_edge(0, 2));
  EXPECT_FALSE(g.has_edge(0, 7));
  EXPECT_FALSE(g.has_edge(-1, 0));
  expect_consistent(g);
}

TEST(Graph, FromEdgesRejectsBadEdges) {
  expect_throw_with<std::invalid_argument>([] { Graph::from_edges(3, {{0, 3}}); }, {"0--3", "0..2"});
  expect_throw_with<std::invalid_argument>([] { Graph::from_edges(3, {{-1, 2}}); }, {"-1--2"});
  expect_throw_with<std::invalid_argument>([] { Graph::from_edges(3, {{1, 1}}); }, {"self loop", "1--1"});
  expect_throw_with<std::invalid_argument>(
      [] {
        Graph::from_edges(3, {{0, 2}, {1, 2}, {2, 0}});
      },
      {"duplicate edge", "0--2"});
  expect_throw_with<std::invalid_argument>([] { Graph::from_edges(0, {}); }, {"at least 1 node"});
}

using EdgeListFile = TempDir;

TEST_F(EdgeListFile, GoodFileRoundTrips) {
  const auto path = write("ring5.txt",
                          "# the 5-agent ring\n"
                          "0 1\n"
                          "\n"
                          "1 2   # trailing comment\n"
                          "  2\t3\n"
                          "4 3\r\n"
                          "0 4\n"
                          "   # indented comment\n");
  const Graph g = depaint::graph::load_edge_list(path, 5);
  const Graph ring = depaint::graph::ring(5);
  EXPECT_EQ(g.num_nodes, 5);
  EXPECT_EQ(g.edges, ring.edges);
  EXPECT_EQ(g.neighbours, ring.neighbours);
}

TEST_F(EdgeListFile, EmptyFileGivesNoEdges) {
  const auto path = write("empty.txt", "# nothing\n\n");
  const Graph g = depaint::graph::load_edge_list(path, 3);
  EXPECT_EQ(g.num_nodes, 3);
  EXPECT_TRUE(g.edges.empty());
}

TEST_F(EdgeListFile, BadLinesNameFileAndLine) {
  struct Case {
    std::string text;
    std::vector<std::string> parts;
  };
  const std::vector<Case> cases = {
      {"0 1\n1 2\na b\n", {"line 3", "expected two integers 'i j', got 'a b'"}},
      {"0 1 2\n", {"line 1", "expected two integers", "'0 1 2'"}},
      {"# c\n0\n", {"line 2", "expected two integers", "'0'"}},
      {"0 1.5\n", {"line 1", "expected two integers"}},
      {"0 1\n\n2 7\n", {"line 3", "node 7 out of range for 5 agents"}},
      {"-1 2\n", {"line 1", "node -1 out of range"}},
      {"0 1\n3 3\n", {"line 2", "self loop 3--3"}},
      {"0 1\n1 2\n# x\n1 0\n", {"line 4", "duplicate edge 0--1", "first given on line 1"}},
  };
  int k = 0;
  for (const auto& c : cases) {
    const auto path = write("bad" + std::to_string(k++) + ".txt", c.text);
    auto parts = c.parts;
    parts.push_back("topology file " + path);
    expect_throw_with<std::runtime_error>([&] { depaint::graph::load_edge_list(path, 5); }, parts);
  }
}

TEST_F(EdgeListFile, MissingFileNamesThePath) {
  const auto path = (dir_ / "does_not_exist.txt").string();
  expect_throw_with<std::runtime_error>([&] { depaint::graph::load_edge_list(path, 3); }, {path, "cannot open"});
}
