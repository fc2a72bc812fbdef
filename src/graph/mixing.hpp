// Mixing matrices W for consensus: Metropolis-Hastings weights and the checks
// of the paper's Assumption 2.
#pragma once

#include <string>

#include <Eigen/Core>

#include "graph/topology.hpp"

namespace depaint::graph {

// W_ij = 1 / (1 + max(deg_i, deg_j)) on edges, W_ii = 1 - sum_j W_ij.
Eigen::MatrixXd metropolis_hastings(const Graph& g);

// Second largest eigenvalue modulus of a symmetric W (< 1 iff the graph is connected).
double second_largest_eigenvalue_modulus(const Eigen::MatrixXd& w);

// Throws std::invalid_argument whose message names the failed check, in this
// order: "not square", "not finite", "not symmetric", "negative weight",
// "not doubly stochastic" (row / column i sums to x), "rows but the graph has"
// (size differs from g), "weight outside the graph's edges" (any W_ij != 0 off
// g's edges), "disconnected (second largest eigenvalue modulus = x >= 1)".
// `g` may be null (then the support is taken from W itself). Tolerance 1e-9.
void validate_mixing(const Eigen::MatrixXd& w, const Graph* g);

// Graph whose edges are the off-diagonal non-zeros of W.
Graph support_graph(const Eigen::MatrixXd& w);

// Square matrix file: n rows of n numbers (whitespace or comma separated),
// '#' comments. Throws std::runtime_error naming the file and line.
Eigen::MatrixXd load_matrix(const std::string& path);

// Everything the config can name: "ring" | "dense" | "bipartite" | "file:PATH"
// (edge list, MH weights) | "matrix:PATH" (W given). Validates before returning.
struct Topology {
  Graph graph;
  Eigen::MatrixXd weights;
  std::string description;
};
Topology make_topology(const std::string& spec, int n);

}  // namespace depaint::graph
