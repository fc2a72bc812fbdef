#include "graph/mixing.hpp"

#include <gtest/gtest.h>

#include <unistd.h>
#include "support/test_support.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using depaint::graph::Graph;
using Eigen::MatrixXd;

namespace {

using depaint::testing::expect_throw_with;

void expect_invalid(const MatrixXd& w, const Graph* g, const std::vector<std::string>& parts) {
  expect_throw_with<std::invalid_argument>([&] { depaint::graph::validate_mixing(w, g); }, parts);
}

MatrixXd mat(int rows, int cols, std::initializer_list<double> values) {
  MatrixXd m(rows, cols);
  auto it = values.begin();
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) m(i, j) = *it++;
  return m;
}

using TempDir = depaint::testing::FileFixture;

}  // namespace

TEST(MetropolisHastings, NamedTopologiesSatisfyAssumption2) {
  for (const char* name : {"ring", "dense", "bipartite"}) {
    for (int n = 2; n <= 8; ++n) {
      SCOPED_TRACE(std::string(name) + " n=" + std::to_string(n));
      const Graph g = depaint::graph::named_topology(name, n);
      const MatrixXd w = depaint::graph::metropolis_hastings(g);
      ASSERT_EQ(w.rows(), n);
      ASSERT_EQ(w.cols(), n);
      EXPECT_EQ(w, w.transpose());  // exactly symmetric by construction
      for (int i = 0; i < n; ++i) {
        EXPECT_NEAR(w.row(i).sum(), 1.0, 1e-12);
        EXPECT_NEAR(w.col(i).sum(), 1.0, 1e-12);
        EXPECT_GT(w(i, i), 0.0);
        for (int j = 0; j < n; ++j) {
          if (i == j) continue;
          EXPECT_EQ(w(i, j) > 0.0, g.has_edge(i, j)) << i << "," << j;
          EXPECT_GE(w(i, j), 0.0);
        }
      }
      EXPECT_LT(depaint::graph::second_largest_eigenvalue_modulus(w), 1.0 - 1e-6);
      EXPECT_NO_THROW(depaint::graph::validate_mixing(w, &g));
      EXPECT_NO_THROW(depaint::graph::validate_mixing(w, nullptr));
      const Graph s = depaint::graph::support_graph(w);
      EXPECT_EQ(s.edges, g.edges);
    }
  }
}

TEST(MetropolisHastings, FiveAgentRingIsAllOneThird) {
  const MatrixXd w = depaint::graph::metropolis_hastings(depaint::graph::ring(5));
  for (int i = 0; i < 5; ++i) {
    for (int j = 0; j < 5; ++j) {
      const int d = (j - i + 5) % 5;
      if (d == 0 || d == 1 || d == 4) {
        EXPECT_DOUBLE_EQ(w(i, j), 1.0 / 3.0) << i << "," << j;
      } else {
        EXPECT_EQ(w(i, j), 0.0) << i << "," << j;
      }
    }
  }
  // W = (I + A)/3 with A the 5-cycle adjacency: eigenvalues (1 + 2 cos(2 pi k / 5)) / 3.
  EXPECT_NEAR(depaint::graph::second_largest_eigenvalue_modulus(w),
              (1.0 + 2.0 * std::cos(2.0 * std::numbers::pi / 5.0)) / 3.0, 1e-12);
}

TEST(MetropolisHastings, FiveAgentBipartiteByHand) {
  // Left {0,1,2} have degree 2, right {3,4} degree 3: every edge weighs 1/(1+3),
  // left diagonals 1 - 2/4, right diagonals 1 - 3/4.
  const MatrixXd expected = mat(5, 5, {0.50, 0.00, 0.00, 0.25, 0.25,  //
                                       0.00, 0.50, 0.00, 0.25, 0.25,  //
                                       0.00, 0.00, 0.50, 0.25, 0.25,  //
                                       0.25, 0.25, 0.25, 0.25, 0.00,  //
                                       0.25, 0.25, 0.25, 0.00, 0.25});
  const MatrixXd w = depaint::graph::metropolis_hastings(depaint::graph::bipartite(5));
  EXPECT_EQ(w, expected);  // all dyadic: exact
}

TEST(MetropolisHastings, TwoAgentsAverage) {
  const MatrixXd w = depaint::graph::metropolis_hastings(depaint::graph::ring(2));
  EXPECT_EQ(w, mat(2, 2, {0.5, 0.5, 0.5, 0.5}));
  EXPECT_NEAR(depaint::graph::second_largest_eigenvalue_modulus(w), 0.0, 1e-12);
}

TEST(Slem, UsesModulusSoPeriodicMatrixFails) {
  const MatrixXd swap = mat(2, 2, {0, 1, 1, 0});  // eigenvalues +1 and -1
  EXPECT_NEAR(depaint::graph::second_largest_eigenvalue_modulus(swap), 1.0, 1e-12);
  expect_invalid(swap, nullptr, {"disconnected", "second largest eigenvalue modulus"});
}

TEST(Validate, NotSquare) {
  expect_invalid(MatrixXd::Constant(2, 3, 1.0 / 3.0), nullptr, {"not square", "2 rows", "3 columns"});
}

TEST(Validate, NotFinite) {
  MatrixXd w = MatrixXd::Constant(2, 2, 0.5);
  w(1, 0) = std::numeric_limits<double>::quiet_NaN();
  expect_invalid(w, nullptr, {"not finite", "W(1,0)"});
  w(1, 0) = std::numeric_limits<double>::infinity();
  expect_invalid(w, nullptr, {"not finite", "W(1,0)", "inf"});
}

TEST(Validate, NotSymmetric) {
  // Rows sum to 1 but W(0,1) != W(1,0); symmetry is checked before stochasticity.
  expect_invalid(mat(2, 2, {0.4, 0.6, 0.5, 0.5}), nullptr, {"not symmetric", "W(0,1) = 0.6", "W(1,0) = 0.5"});
}

TEST(Validate, NegativeWeight) {
  expect_invalid(mat(2, 2, {1.5, -0.5, -0.5, 1.5}), nullptr, {"negative weight", "W(0,1) = -0.5"});
}

TEST(Validate, RowsNotSummingToOne) {
  // The public reference's 2-agent ring.
  const double t = 1.0 / 3.0;
  expect_invalid(mat(2, 2, {t, t, t, t}), nullptr, {"not doubly stochastic", "row 0 sums to 0.6667"});
  MatrixXd w = depaint::graph::metropolis_hastings(depaint::graph::ring(4));
  w(1, 1) += 1e-7;
  expect_invalid(w, nullptr, {"not doubly stochastic", "row 1 sums to 1.0000001"});
}

TEST(Validate, ToleranceAcceptsRoundingNoise) {
  MatrixXd w = depaint::graph::metropolis_hastings(depaint::graph::ring(4));
  w(1, 1) += 1e-12;
  EXPECT_NO_THROW(depaint::graph::validate_mixing(w, nullptr));
}

TEST(Validate, WeightOutsideTheGraphsEdges) {
  const Graph path = Graph::from_edges(3, {{0, 1}, {1, 2}});
  const MatrixXd w = depaint::graph::metropolis_hastings(depaint::graph::dense(3));
  expect_invalid(w, &path, {"weight outside the graph's edges", "W(0,2)", "0--2 is not an edge"});
  const Graph other_size = depaint::graph::dense(4);
  expect_invalid(w, &other_size, {"3 rows", "4 nodes"});
}

TEST(Validate, Disconnected) {
  // The public reference's 2-agent bipartite: no communication at all.
  expect_invalid(MatrixXd::Identity(2, 2), nullptr, {"disconnected", "second largest eigenvalue modulus = 1"});
  MatrixXd blocks = MatrixXd::Zero(4, 4);
  blocks.topLeftCorner(2, 2).setConstant(0.5);
  blocks.bottomRightCorner(2, 2).setConstant(0.5);
  expect_invalid(blocks, nullptr, {"disconnected"});
  const Graph two_pairs = Graph::from_edges(4, {{0, 1}, {2, 3}});
  expect_invalid(depaint::graph::metropolis_hastings(two_pairs), &two_pairs, {"disconnected"});
}

TEST(Validate, ChecksInOrder) {
  // NaN and asymmetric: finiteness first.
  expect_invalid(mat(2, 2, {std::nan(""), 0.9, 0.1, 0.5}), nullptr, {"not finite"});
  // Negative and rows wrong: negativity first.
  expect_invalid(mat(2, 2, {0.1, -0.2, -0.2, 0.1}), nullptr, {"negative weight"});
}

TEST(SupportGraph, OffDiagonalNonZeros) {
  const MatrixXd w = mat(3, 3, {0.7, 0.3, 0.0, 0.3, 0.7, 0.0, 0.0, 0.0, 1.0});
  const Graph g = depaint::graph::support_graph(w);
  EXPECT_EQ(g.num_nodes, 3);
  EXPECT_EQ(g.edges, (std::vector<std::pair<int, int>>{{0, 1}}));
}

using MatrixFile = TempDir;

TEST_F(MatrixFile, GoodFileRoundTrips) {
  const auto path = write("w.txt",
                          "# ring of 3 = dense of 3\n"
                          "0.3333333333333333, 0.3333333333333333, 0.3333333333333333\n"
                          "\n"
                          "0.3333333333333333 0.3333333333333333\t0.3333333333333333 # row 1\n"
                          "+0.3333333333333333,0.3333333333333333 , 0.3333333333333333\r\n");
  const MatrixXd w = depaint::graph::load_matrix(path);
  ASSERT_EQ(w.rows(), 3);
  ASSERT_EQ(w.cols(), 3);
  EXPECT_TRUE(w.isApprox(depaint::graph::metropolis_hastings(depaint::graph::ring(3)), 1e-15));
}

TEST_F(MatrixFile, BadFilesNameFileAndLine) {
  const auto bad_number = write("a.txt", "0.5 0.5\n# c\n0.5 x\n");
  expect_throw_with<std::runtime_error>([&] { depaint::graph::load_matrix(bad_number); },
                                        {"matrix file " + bad_number, "line 3", "'x' is not a number"});
  const auto ragged = write("b.txt", "0.5 0.5\n0.5 0.25 0.25\n");
  expect_throw_with<std::runtime_error>([&] { depaint::graph::load_matrix(ragged); },
                                        {"matrix file " + ragged, "line 2", "expected 2 numbers", "got 3"});
  const auto rect = write("c.txt", "0.5 0.5\n0.5 0.5\n0.5 0.5\n");
  expect_throw_with<std::runtime_error>([&] { depaint::graph::load_matrix(rect); },
                                        {"matrix file " + rect, "not square", "3 rows of 2"});
  const auto empty = write("d.txt", "# only a comment\n");
  expect_throw_with<std::runtime_error>([&] { depaint::graph::load_matrix(empty); }, {empty, "no rows"});
  const auto missing = (dir_ / "missing.txt").string();
  expect_throw_with<std::runtime_error>([&] { depaint::graph::load_matrix(missing); }, {missing, "cannot open"});
}

using MakeTopology = TempDir;

TEST_F(MakeTopology, NamedSpecs) {
  for (const char* name : {"ring", "dense", "bipartite"}) {
    const auto t = depaint::graph::make_topology(name, 5);
    const Graph g = depaint::graph::named_topology(name, 5);
    EXPECT_EQ(t.graph.edges, g.edges);
    EXPECT_EQ(t.weights, depaint::graph::metropolis_hastings(g));
    EXPECT_NE(t.description.find(name), std::string::npos);
  }
}

// A team of one trains alone: W = [[1]] (mixing is the identity), SLEM defined as 0.
TEST_F(MakeTopology, OneAgentIsTheIdentity) {
  for (const char* name : {"ring", "dense", "bipartite"}) {
    const auto t = depaint::graph::make_topology(name, 1);
    EXPECT_EQ(t.graph.num_nodes, 1) << name;
    EXPECT_TRUE(t.graph.edges.empty()) << name;
    EXPECT_EQ(t.weights, mat(1, 1, {1.0})) << name;
    EXPECT_EQ(depaint::graph::second_largest_eigenvalue_modulus(t.weights), 0.0) << name;
  }
  const auto t = depaint::graph::make_topology("matrix:" + write("one.txt", "1\n"), 1);
  EXPECT_EQ(t.weights, mat(1, 1, {1.0}));
  expect_throw_with<std::invalid_argument>(
      [&] { depaint::graph::make_topology("matrix:" + write("half.txt", "0.5\n"), 1); }, {"not doubly stochastic"});
}

TEST_F(MakeTopology, TwoAgentsIsTheSingleEdgeWithHalfWeights) {
  for (const char* name : {"ring", "dense", "bipartite"}) {
    const auto t = depaint::graph::make_topology(name, 2);
    EXPECT_EQ(t.graph.edges, (std::vector<std::pair<int, int>>{{0, 1}})) << name;
    EXPECT_EQ(t.weights, mat(2, 2, {0.5, 0.5, 0.5, 0.5})) << name;
  }
}

TEST_F(MakeTopology, EdgeListSpec) {
  const auto path = write("star.txt", "0 1\n0 2\n0 3\n");
  const auto t = depaint::graph::make_topology("file:" + path, 4);
  EXPECT_EQ(t.graph.degree(0), 3);
  EXPECT_DOUBLE_EQ(t.weights(0, 1), 0.25);
  EXPECT_DOUBLE_EQ(t.weights(0, 0), 0.25);
  EXPECT_DOUBLE_EQ(t.weights(1, 1), 0.75);
  EXPECT_NE(t.description.find(path), std::string::npos);

  const auto split = write("split.txt", "0 1\n2 3\n");
  expect_throw_with<std::invalid_argument>([&] { depaint::graph::make_topology("file:" + split, 4); },
                                           {split, "disconnected"});
  expect_throw_with<std::runtime_error>([&] { depaint::graph::make_topology("file:" + path, 3); },
                                        {path, "line 3", "node 3 out of range for 3 agents"});
}

TEST_F(MakeTopology, MatrixSpec) {
  const auto path = write("w.txt", "0.5 0.5 0\n0.5 0.25 0.25\n0 0.25 0.75\n");
  const auto t = depaint::graph::make_topology("matrix:" + path, 3);
  EXPECT_EQ(t.graph.edges, (std::vector<std::pair<int, int>>{{0, 1}, {1, 2}}));
  EXPECT_DOUBLE_EQ(t.weights(2, 2), 0.75);

  expect_throw_with<std::invalid_argument>([&] { depaint::graph::make_topology("matrix:" + path, 4); },
                                           {"matrix file " + path + " has 3 rows but agents = 4"});
  const auto bad = write("bad.txt",
                         "0.3333333333333333 0.3333333333333333\n"
                         "0.3333333333333333 0.3333333333333333\n");
  expect_throw_with<std::invalid_argument>([&] { depaint::graph::make_topology("matrix:" + bad, 2); },
                                           {bad, "not doubly stochastic", "row 0 sums to 0.6667"});
  const auto ident = write("id.txt", "1 0\n0 1\n");
  expect_throw_with<std::invalid_argument>([&] { depaint::graph::make_topology("matrix:" + ident, 2); },
                                           {ident, "disconnected"});
}

TEST_F(MakeTopology, BadSpecs) {
  for (const std::string spec : {"star", "file:", "matrix:", "Ring", ""}) {
    expect_throw_with<std::invalid_argument>(
        [&] { depaint::graph::make_topology(spec, 3); },
        {"unknown topology '" + spec + "'", "ring", "dense", "bipartite", "file:PATH", "matrix:PATH"});
  }
  expect_throw_with<std::invalid_argument>([] { depaint::graph::make_topology("ring", 0); },
                                           {"need at least 1 agent", "got 0"});
}
