#include "io/metrics.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <set>
#include <stdexcept>
#include <string_view>
#include <system_error>

#include "io/atomic_file.hpp"

namespace depaint::io {

namespace {

// The fixed columns, in file order; the extras follow them.
constexpr const char* kBaseColumns[] = {
    "iteration",           "env_steps",       "objective_return", "utility_return", "constraint_violation",
    "peak_violation_rate", "consensus_error", "lambda_mean",      "wall_seconds"};

bool is_base_column(const std::string& name) {
  for (const char* c : kBaseColumns)
    if (name == c) return true;
  return false;
}

std::vector<std::string> extra_names(const MetricsRow& row) {
  std::vector<std::string> names;
  names.reserve(row.extra.size());
  for (const auto& [name, value] : row.extra) names.push_back(name);
  return names;
}

std::string join(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) {
    if (!out.empty()) out += ',';
    out += n;
  }
  return out.empty() ? "(none)" : out;
}

std::string header_line(const std::vector<std::string>& extras) {
  std::string out;
  for (const char* c : kBaseColumns) {
    if (!out.empty()) out += ',';
    out += c;
  }
  for (const auto& n : extras) {
    out += ',';
    out += n;
  }
  return out + '\n';
}

}  // namespace

std::string format_double(double v) {
  // Fixed spellings for non-finite values: NaN bits do not survive a text round trip anyway.
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  // "%.15g" when 15 significant digits read back to the same double, else the
  // fewer of 16 or 17 that do (the spelling metrics.csv has always had). No
  // precision below the shortest round-trip digit count (std::to_chars without
  // a precision) can read back, so the search starts there; the nearest
  // decimal of that length may still miss (the shortest is not always the
  // nearest), hence the check. to_chars: no locale in the text.
  char buffer[64];
  const auto shortest = std::to_chars(buffer, buffer + sizeof buffer, v, std::chars_format::scientific);
  if (shortest.ec != std::errc()) throw std::logic_error("format_double: to_chars failed");
  int digits = 0;
  for (const char* c = buffer; c != shortest.ptr && *c != 'e'; ++c) digits += *c >= '0' && *c <= '9';
  for (int precision = std::max(15, digits);; ++precision) {
    const auto [end, ec] = std::to_chars(buffer, buffer + sizeof buffer, v, std::chars_format::general, precision);
    if (ec != std::errc()) throw std::logic_error("format_double: to_chars failed");
    double back = 0;
    std::from_chars(buffer, end, back);
    // Compare bits, not values, so -0.0 keeps its sign.
    if (precision >= 17 || std::memcmp(&back, &v, sizeof v) == 0) return std::string(buffer, end);
  }
}

MetricsWriter::MetricsWriter(std::string path) : path_(std::move(path)) {}

void MetricsWriter::append(const MetricsRow& row) {
  const std::vector<std::string> names = extra_names(row);
  if (rows_.empty()) {
    std::set<std::string> seen;
    for (const auto& n : names) {
      if (n.empty() || n.find_first_of(",\n\r\"") != std::string::npos)
        throw std::runtime_error(path_ + ": bad extra column name \"" + n + "\"");
      if (is_base_column(n) || !seen.insert(n).second)
        throw std::runtime_error(path_ + ": duplicate column name \"" + n + "\"");
    }
    text_ = header_line(names);
  } else if (names != extra_names(rows_.front())) {
    // A CSV has one header: a row with other columns cannot be represented.
    throw std::runtime_error(path_ + ": iteration " + std::to_string(row.iteration) + " has extra columns [" +
                             join(names) + "], the first row had [" + join(extra_names(rows_.front())) + "]");
  }
  std::string line = std::to_string(row.iteration) + "," + std::to_string(row.env_steps);
  for (double v : {row.objective_return, row.utility_return, row.constraint_violation, row.peak_violation_rate,
                   row.consensus_error, row.lambda_mean, row.wall_seconds})
    (line += ',') += format_double(v);
  for (const auto& [name, v] : row.extra) (line += ',') += format_double(v);
  text_ += line + '\n';
  rows_.push_back(row);
}

void MetricsWriter::flush() {
  if (rows_.empty()) {
    // No row yet: the header alone, so the file exists and names its columns.
    write_file_atomic(path_, header_line({}));
    return;
  }
  write_file_atomic(path_, text_);
}

std::map<std::string, std::vector<double>> read_metrics_csv(const std::string& path) {
  const std::string text = read_file(path);
  auto error = [&](std::size_t line, const std::string& what) {
    return std::runtime_error(path + ":" + std::to_string(line) + ": " + what);
  };
  auto split = [](std::string_view line) {
    std::vector<std::string_view> fields;
    std::size_t start = 0;
    while (true) {
      std::size_t comma = line.find(',', start);
      fields.push_back(line.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
      if (comma == std::string_view::npos) break;
      start = comma + 1;
    }
    return fields;
  };

  std::vector<std::string> columns;
  std::map<std::string, std::vector<double>> out;
  std::size_t pos = 0, line_no = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    std::string_view line(text.data() + pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);  // tolerate CRLF edits
    if (line.empty()) {
      // Only a blank last line (the final newline) is harmless; a gap means a damaged file.
      if (pos < text.size()) throw error(line_no, "empty line");
      continue;
    }
    const auto fields = split(line);
    if (columns.empty()) {
      for (auto f : fields) {
        std::string name(f);
        if (name.empty()) throw error(line_no, "empty column name in header");
        if (out.count(name)) throw error(line_no, "duplicate column \"" + name + "\"");
        out[name];
        columns.push_back(name);
      }
      continue;
    }
    if (fields.size() != columns.size())
      throw error(line_no,
                  "expected " + std::to_string(columns.size()) + " fields, got " + std::to_string(fields.size()));
    for (std::size_t k = 0; k < fields.size(); ++k) {
      const auto f = fields[k];
      double v = 0;
      auto [ptr, ec] = std::from_chars(f.data(), f.data() + f.size(), v);
      if (f.empty() || ec != std::errc() || ptr != f.data() + f.size())
        throw error(line_no, "column " + columns[k] + ": not a number: \"" + std::string(f) + "\"");
      out[columns[k]].push_back(v);
    }
  }
  if (columns.empty()) throw std::runtime_error(path + ": empty file (no header)");
  return out;
}

}  // namespace depaint::io
