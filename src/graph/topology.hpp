// Communication graphs: the paper's named topologies and user-given ones.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace depaint::graph {

// Undirected simple graph on agents 0..n-1.
struct Graph {
  int num_nodes = 0;
  std::vector<std::pair<int, int>> edges;    // each undirected edge once, (min, max), sorted
  std::vector<std::vector<int>> neighbours;  // sorted ascending, self excluded

  static Graph from_edges(int num_nodes,
                          std::vector<std::pair<int, int>> edges);  // validates, throws std::invalid_argument
  int degree(int node) const { return static_cast<int>(neighbours[node].size()); }
  bool has_edge(int a, int b) const;
};

// Named topologies for any n >= 1. With n = 1 every name is the lone node (no edges),
// with n = 2 the single edge.
Graph ring(int n);       // i -- i+1 (mod n)
Graph dense(int n);      // complete graph
Graph bipartite(int n);  // complete bipartite between {0..n-3} and {n-2, n-1}
// "ring" | "dense" | "bipartite"; throws std::invalid_argument naming the unknown name.
Graph named_topology(const std::string& name, int n);

// Text edge list file: one "i j" per line (0-based), '#' comments and blank lines allowed.
// Throws std::runtime_error naming the file and line on any problem.
Graph load_edge_list(const std::string& path, int expected_nodes);

}  // namespace depaint::graph
