#include "graph/mixing.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string_view>
#include <vector>

#include <Eigen/Eigenvalues>

namespace depaint::graph {

namespace {

constexpr double kTol = 1e-9;

std::string fmt(double x, int precision) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", precision, x);
  return buf;
}

// Short (4 significant digits) unless that would print a failing value as the
// value it should have had, e.g. a row sum of 1 + 1e-8 shown as "1".
std::string show(double x, double expected) {
  for (int p = 4; p < 17; ++p) {
    const std::string s = fmt(x, p);
    if (std::strtod(s.c_str(), nullptr) != expected) return s;
  }
  return fmt(x, 17);
}
std::string show(double x) { return fmt(x, 4); }

std::string entry(Eigen::Index i, Eigen::Index j) { return "W(" + std::to_string(i) + "," + std::to_string(j) + ")"; }

[[noreturn]] void reject(const std::string& what) { throw std::invalid_argument("mixing matrix " + what); }

}  // namespace

Eigen::MatrixXd metropolis_hastings(const Graph& g) {
  const int n = g.num_nodes;
  Eigen::MatrixXd w = Eigen::MatrixXd::Zero(n, n);
  for (const auto& [a, b] : g.edges) {
    const double wab = 1.0 / (1.0 + std::max(g.degree(a), g.degree(b)));
    w(a, b) = wab;
    w(b, a) = wab;
  }
  // Sum the row in ascending column order so the diagonal does not depend on
  // edge order.
  for (int i = 0; i < n; ++i) {
    double off = 0.0;
    for (int j : g.neighbours[i]) off += w(i, j);
    w(i, i) = 1.0 - off;
  }
  return w;
}

double second_largest_eigenvalue_modulus(const Eigen::MatrixXd& w) {
  if (w.rows() != w.cols()) {
    throw std::invalid_argument("second largest eigenvalue modulus: matrix is not square");
  }
  if (w.rows() < 2) return 0.0;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(w, Eigen::EigenvaluesOnly);
  if (solver.info() != Eigen::Success) {
    throw std::runtime_error("second largest eigenvalue modulus: eigen decomposition failed");
  }
  std::vector<double> moduli;
  for (Eigen::Index k = 0; k < solver.eigenvalues().size(); ++k) {
    moduli.push_back(std::abs(solver.eigenvalues()[k]));
  }
  // Moduli, not signed values: an eigenvalue -1 (a periodic, bipartite-like W)
  // also prevents consensus.
  std::sort(moduli.begin(), moduli.end(), std::greater<>());
  return moduli[1];
}

void validate_mixing(const Eigen::MatrixXd& w, const Graph* g) {
  const Eigen::Index n = w.rows();
  if (n != w.cols() || n == 0) {
    reject("is not square: " + std::to_string(w.rows()) + " rows, " + std::to_string(w.cols()) + " columns");
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < n; ++j) {
      if (!std::isfinite(w(i, j))) reject("is not finite: " + entry(i, j) + " = " + show(w(i, j)));
    }
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = i + 1; j < n; ++j) {
      if (std::abs(w(i, j) - w(j, i)) > kTol) {
        reject("is not symmetric: " + entry(i, j) + " = " + show(w(i, j), w(j, i)) + " but " + entry(j, i) + " = " +
               show(w(j, i), w(i, j)));
      }
    }
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < n; ++j) {
      if (w(i, j) < -kTol) reject("has a negative weight: " + entry(i, j) + " = " + show(w(i, j)));
    }
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    const double s = w.row(i).sum();
    if (std::abs(s - 1.0) > kTol) {
      reject("is not doubly stochastic: row " + std::to_string(i) + " sums to " + show(s, 1.0));
    }
  }
  // Implied by symmetry + rows up to tolerance, but cheap and explicit.
  for (Eigen::Index j = 0; j < n; ++j) {
    const double s = w.col(j).sum();
    if (std::abs(s - 1.0) > kTol) {
      reject("is not doubly stochastic: column " + std::to_string(j) + " sums to " + show(s, 1.0));
    }
  }
  if (g != nullptr) {
    if (g->num_nodes != n) {
      reject("has " + std::to_string(n) + " rows but the graph has " + std::to_string(g->num_nodes) + " nodes");
    }
    // Exact zero: the communicator only reads from graph neighbours, so any
    // non-zero weight off the edges would silently be dropped.
    for (Eigen::Index i = 0; i < n; ++i) {
      for (Eigen::Index j = 0; j < n; ++j) {
        if (i != j && w(i, j) != 0.0 && !g->has_edge(static_cast<int>(i), static_cast<int>(j))) {
          reject("has weight outside the graph's edges: " + entry(i, j) + " = " + show(w(i, j)) + " but " +
                 std::to_string(i) + "--" + std::to_string(j) + " is not an edge");
        }
      }
    }
  }
  const double slem = second_largest_eigenvalue_modulus(w);
  if (!(slem < 1.0 - kTol)) {
    reject("is disconnected (second largest eigenvalue modulus = " + show(slem, 0.0) +
           " >= 1): consensus needs a connected graph (Assumption 2)");
  }
}

Graph support_graph(const Eigen::MatrixXd& w) {
  if (w.rows() != w.cols()) {
    throw std::invalid_argument("support graph: mixing matrix is not square: " + std::to_string(w.rows()) + " rows, " +
                                std::to_string(w.cols()) + " columns");
  }
  const int n = static_cast<int>(w.rows());
  std::vector<std::pair<int, int>> edges;
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      if (w(i, j) != 0.0 || w(j, i) != 0.0) edges.emplace_back(i, j);
    }
  }
  return Graph::from_edges(n, std::move(edges));
}

Eigen::MatrixXd load_matrix(const std::string& path) {
  // A regular file only: /dev/zero or a FIFO would be read for ever.
  if (std::error_code ec; !std::filesystem::is_regular_file(path, ec))
    throw std::runtime_error("matrix file " + path + ": " +
                             (std::filesystem::exists(path, ec) ? "not a regular file" : "cannot open for reading"));
  std::ifstream in(path);
  if (!in) throw std::runtime_error("matrix file " + path + ": cannot open for reading");
  const auto fail = [&](int line_no, const std::string& what) {
    throw std::runtime_error("matrix file " + path + ", line " + std::to_string(line_no) + ": " + what);
  };
  std::vector<std::vector<double>> rows;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (const auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
    std::vector<double> row;
    std::string_view rest(line);
    const auto is_sep = [](char c) { return c == ' ' || c == '\t' || c == ',' || c == '\r'; };
    while (true) {
      while (!rest.empty() && is_sep(rest.front())) rest.remove_prefix(1);
      if (rest.empty()) break;
      std::size_t len = 0;
      while (len < rest.size() && !is_sep(rest[len])) ++len;
      const std::string_view token = rest.substr(0, len);
      // from_chars rejects a leading '+', which people do write ("+0.5").
      const std::string_view digits = token.size() > 1 && token.front() == '+' ? token.substr(1) : token;
      double value = 0.0;
      const auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), value);
      if (ec != std::errc() || ptr != digits.data() + digits.size()) {
        fail(line_no, std::string("'").append(token).append("' is not a number"));
      }
      row.push_back(value);
      rest.remove_prefix(len);
    }
    if (row.empty()) continue;
    if (!rows.empty() && row.size() != rows.front().size()) {
      fail(line_no, "expected " + std::to_string(rows.front().size()) + " numbers (as in the first row), got " +
                        std::to_string(row.size()));
    }
    rows.push_back(std::move(row));
  }
  if (in.bad()) throw std::runtime_error("matrix file " + path + ": read error");
  if (rows.empty()) throw std::runtime_error("matrix file " + path + ": no rows");
  const std::size_t n = rows.size();
  if (rows.front().size() != n) {
    throw std::runtime_error("matrix file " + path + ": not square: " + std::to_string(n) + " rows of " +
                             std::to_string(rows.front().size()) + " numbers");
  }
  Eigen::MatrixXd w(n, n);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < n; ++j) w(i, j) = rows[i][j];
  }
  return w;
}

Topology make_topology(const std::string& spec, int n) {
  // n = 1 is allowed: W = [[1]], whose second largest eigenvalue modulus is defined as 0.
  if (n < 1) {
    throw std::invalid_argument("agents: need at least 1 agent for a communication graph, got " + std::to_string(n));
  }
  const auto agents = " (" + std::to_string(n) + " agents)";
  // Prefix validation failures with where the matrix came from.
  const auto validated = [](const std::string& where, const Eigen::MatrixXd& w, const Graph* g) {
    try {
      validate_mixing(w, g);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(where + ": " + e.what());
    }
  };
  Topology t;
  if (spec == "ring" || spec == "dense" || spec == "bipartite") {
    t.graph = named_topology(spec, n);
    t.weights = metropolis_hastings(t.graph);
    validated("topology " + spec, t.weights, &t.graph);
    t.description = spec + agents + ", Metropolis-Hastings weights";
    return t;
  }
  const auto starts_with = [&](std::string_view prefix) { return spec.rfind(prefix, 0) == 0; };
  if (starts_with("file:") && spec.size() > 5) {
    const std::string path = spec.substr(5);
    t.graph = load_edge_list(path, n);
    t.weights = metropolis_hastings(t.graph);
    validated("topology file " + path, t.weights, &t.graph);
    t.description = "edge list " + path + agents + ", Metropolis-Hastings weights";
    return t;
  }
  if (starts_with("matrix:") && spec.size() > 7) {
    const std::string path = spec.substr(7);
    t.weights = load_matrix(path);
    if (t.weights.rows() != n) {
      throw std::invalid_argument("matrix file " + path + " has " + std::to_string(t.weights.rows()) +
                                  " rows but agents = " + std::to_string(n));
    }
    // Validate first: support_graph of a non-symmetric W would hide the asymmetry.
    validated("matrix file " + path, t.weights, nullptr);
    t.graph = support_graph(t.weights);
    t.description = "mixing matrix " + path + agents;
    return t;
  }
  throw std::invalid_argument("unknown topology '" + spec +
                              "': valid forms are ring, dense, bipartite, file:PATH (edge list, "
                              "Metropolis-Hastings weights), matrix:PATH (mixing matrix W)");
}

}  // namespace depaint::graph
