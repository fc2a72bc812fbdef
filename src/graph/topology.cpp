#include "graph/topology.hpp"

#include <algorithm>
#include <charconv>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string_view>

namespace depaint::graph {

namespace {

void require_agents(int n) {
  // n = 1 is a team of one (e.g. a lone predator against scripted prey): a single node, W = [[1]].
  if (n < 1) {
    throw std::invalid_argument("agents: need at least 1 agent for a communication graph, got " + std::to_string(n));
  }
}

std::string edge_name(int a, int b) { return std::to_string(a) + "--" + std::to_string(b); }

// Whole-token integer parse: "1x", "1.5" or "" are not integers.
bool parse_int(std::string_view token, int& out) {
  const char* first = token.data();
  const char* last = first + token.size();
  auto [ptr, ec] = std::from_chars(first, last, out);
  return ec == std::errc() && ptr == last && !token.empty();
}

std::string_view trim(std::string_view s) {
  const auto not_space = [](char c) { return c != ' ' && c != '\t' && c != '\r' && c != '\n'; };
  while (!s.empty() && !not_space(s.front())) s.remove_prefix(1);
  while (!s.empty() && !not_space(s.back())) s.remove_suffix(1);
  return s;
}

}  // namespace

Graph Graph::from_edges(int num_nodes, std::vector<std::pair<int, int>> edges) {
  if (num_nodes < 1) {
    throw std::invalid_argument("graph: need at least 1 node, got " + std::to_string(num_nodes));
  }
  for (auto& [a, b] : edges) {
    if (a < 0 || a >= num_nodes || b < 0 || b >= num_nodes) {
      throw std::invalid_argument("graph: edge " + edge_name(a, b) + " has a node outside 0.." +
                                  std::to_string(num_nodes - 1));
    }
    if (a == b) throw std::invalid_argument("graph: self loop " + edge_name(a, b));
    if (a > b) std::swap(a, b);
  }
  std::sort(edges.begin(), edges.end());
  // After normalising to (min, max), 1--0 and 0--1 are the same edge.
  const auto dup = std::adjacent_find(edges.begin(), edges.end());
  if (dup != edges.end()) {
    throw std::invalid_argument("graph: duplicate edge " + edge_name(dup->first, dup->second));
  }
  Graph g;
  g.num_nodes = num_nodes;
  g.neighbours.assign(static_cast<std::size_t>(num_nodes), {});
  for (const auto& [a, b] : edges) {
    g.neighbours[a].push_back(b);
    g.neighbours[b].push_back(a);
  }
  // Edges are sorted, so each list is filled in order for the larger end but
  // not necessarily for the smaller end; sort to honour the contract.
  for (auto& nb : g.neighbours) std::sort(nb.begin(), nb.end());
  g.edges = std::move(edges);
  return g;
}

bool Graph::has_edge(int a, int b) const {
  if (a < 0 || a >= num_nodes || b < 0 || b >= num_nodes) return false;
  const auto& nb = neighbours[a];
  return std::binary_search(nb.begin(), nb.end(), b);
}

Graph ring(int n) {
  require_agents(n);
  std::vector<std::pair<int, int>> edges;
  // n = 2: the wrap-around edge 1--0 is the edge 0--1 again; keep it once.
  // n = 1: no edge at all (0--0 would be a self loop).
  const int count = n == 1 ? 0 : n == 2 ? 1 : n;
  for (int i = 0; i < count; ++i) edges.emplace_back(i, (i + 1) % n);
  return Graph::from_edges(n, std::move(edges));
}

Graph dense(int n) {
  require_agents(n);
  std::vector<std::pair<int, int>> edges;
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) edges.emplace_back(i, j);
  }
  return Graph::from_edges(n, std::move(edges));
}

Graph bipartite(int n) {
  require_agents(n);
  // With 2 agents the left side {0..n-3} is empty, which would leave no
  // communication at all; every named topology is the single edge instead.
  if (n == 2) return Graph::from_edges(2, {{0, 1}});
  std::vector<std::pair<int, int>> edges;
  for (int i = 0; i <= n - 3; ++i) {
    edges.emplace_back(i, n - 2);
    edges.emplace_back(i, n - 1);
  }
  return Graph::from_edges(n, std::move(edges));
}

Graph named_topology(const std::string& name, int n) {
  if (name == "ring") return ring(n);
  if (name == "dense") return dense(n);
  if (name == "bipartite") return bipartite(n);
  throw std::invalid_argument("unknown topology '" + name + "': valid names are ring, dense, bipartite");
}

Graph load_edge_list(const std::string& path, int expected_nodes) {
  require_agents(expected_nodes);
  // A regular file only: /dev/zero or a FIFO would be read for ever.
  if (std::error_code ec; !std::filesystem::is_regular_file(path, ec))
    throw std::runtime_error("topology file " + path + ": " +
                             (std::filesystem::exists(path, ec) ? "not a regular file" : "cannot open for reading"));
  std::ifstream in(path);
  if (!in) throw std::runtime_error("topology file " + path + ": cannot open for reading");
  const auto fail = [&](int line_no, const std::string& what) {
    throw std::runtime_error("topology file " + path + ", line " + std::to_string(line_no) + ": " + what);
  };
  std::vector<std::pair<int, int>> edges;
  std::map<std::pair<int, int>, int> first_line;  // edge -> line where it was first given
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    std::string_view content(line);
    if (const auto hash = content.find('#'); hash != std::string_view::npos) {
      content = content.substr(0, hash);
    }
    content = trim(content);
    if (content.empty()) continue;
    std::istringstream fields{std::string(content)};
    std::string ta, tb, extra;
    int a = 0, b = 0;
    const bool two_ints = (fields >> ta >> tb) && !(fields >> extra) && parse_int(ta, a) && parse_int(tb, b);
    if (!two_ints) fail(line_no, "expected two integers 'i j', got '" + std::string(content) + "'");
    for (int v : {a, b}) {
      if (v < 0 || v >= expected_nodes) {
        fail(line_no, "node " + std::to_string(v) + " out of range for " + std::to_string(expected_nodes) +
                          " agents (valid 0.." + std::to_string(expected_nodes - 1) + ")");
      }
    }
    if (a == b) fail(line_no, "self loop " + edge_name(a, b));
    const auto key = std::minmax(a, b);
    const auto [it, inserted] = first_line.emplace(std::pair<int, int>(key.first, key.second), line_no);
    if (!inserted) {
      fail(line_no, "duplicate edge " + edge_name(key.first, key.second) + " (first given on line " +
                        std::to_string(it->second) + ")");
    }
    edges.emplace_back(a, b);
  }
  if (in.bad()) throw std::runtime_error("topology file " + path + ": read error");
  return Graph::from_edges(expected_nodes, std::move(edges));
}

}  // namespace depaint::graph
