#include "io/config.hpp"

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <sstream>
#include <string_view>
#include <variant>

#include <toml++/toml.h>

#include "env/registry.hpp"
#include "io/atomic_file.hpp"
#include "io/config_checks.hpp"
#include "io/footprint.hpp"
#include "io/metrics.hpp"  // format_double: one canonical spelling of a double
#include "io/safe_files.hpp"

namespace depaint::io {

namespace {

enum class Kind { kInt, kSeed, kFloat, kBool, kString };

// A numeric interval (the tasks' options use the same one); infinite ends are open.
using Range = env::OptionRange;
using env::above;
using env::at_least;
using env::closed;
using env::half_open_above;
const Range kAny{};

std::string range_text(const Range& r) {
  auto num = [](double v) { return std::isinf(v) ? std::string(v > 0 ? "inf" : "-inf") : format_double(v); };
  return std::string(r.lo_open ? "(" : "[") + num(r.lo) + ", " + num(r.hi) + (r.hi_open ? ")" : "]");
}

// One configuration key. Accessors return a reference into a RunConfig, so the
// table below is the single place that maps file keys to struct fields.
struct Spec {
  std::string key;    // full dotted key, its canonical place in the file
  std::string alias;  // last component, accepted by --set ("" when the key is already top level)
  Kind kind = Kind::kInt;
  std::string meaning;
  Range range = kAny;
  std::vector<std::string> choices;  // for strings; empty: any (see check_string)
  int* (*int_ref)(RunConfig&) = nullptr;
  std::uint64_t* (*seed_ref)(RunConfig&) = nullptr;
  double* (*float_ref)(RunConfig&) = nullptr;
  bool* (*bool_ref)(RunConfig&) = nullptr;
  // Strings go through get/set so an enum (advantage) can look like one.
  std::string (*get_string)(const RunConfig&) = nullptr;
  void (*set_string)(RunConfig&, const std::string&) = nullptr;
  // A task's option (env.agents, env.box, ...): its values go to RunConfig::task.options,
  // once env.name is known (see resolve_task). The key's type, range and meaning are the
  // first registered task's; each task checks its own range.
  bool task_option = false;
  // An integer task option may also take one word (env.prey = "scripted").
  std::string int_word;
  std::string range_note;  // appended to out-of-range messages (" for predator_prey")
  // A learner's option: the learner's name (its [<name>] section); the value goes to
  // RunConfig::learner once `algorithm` is known (see resolve_learner).
  std::string learner;
  // A problem setting (algo::ProblemSettings): top level, and accepted in any
  // learner's section too, where resolved files before ProblemSettings wrote it.
  bool problem = false;
};

Spec make_spec(std::string key, Kind kind, std::string meaning, Range r = kAny) {
  Spec s;
  s.key = std::move(key);
  s.kind = kind;
  s.meaning = std::move(meaning);
  s.range = r;
  return s;
}

Spec int_key(std::string key, Range r, int* (*ref)(RunConfig&), std::string meaning) {
  Spec s = make_spec(std::move(key), Kind::kInt, std::move(meaning), r);
  s.int_ref = ref;
  return s;
}
Spec float_key(std::string key, Range r, double* (*ref)(RunConfig&), std::string meaning) {
  Spec s = make_spec(std::move(key), Kind::kFloat, std::move(meaning), r);
  s.float_ref = ref;
  return s;
}
Spec string_key(std::string key, std::vector<std::string> choices, std::string (*get)(const RunConfig&),
                void (*set)(RunConfig&, const std::string&), std::string meaning) {
  Spec s = make_spec(std::move(key), Kind::kString, std::move(meaning));
  s.choices = std::move(choices);
  s.get_string = get;
  s.set_string = set;
  return s;
}

// (env::OptionValue is algo::LearnerValue's variant: one kind_of serves both.)

Kind kind_of(const algo::LearnerValue& v) {
  switch (v.index()) {
    case 0: return Kind::kInt;
    case 1: return Kind::kFloat;
    case 2: return Kind::kBool;
    default: return Kind::kString;
  }
}

// The config key of a learner's option.
Spec learner_option_spec(const algo::LearnerSpec& learner, const algo::LearnerOption& o) {
  const algo::LearnerOptions defaults = learner.default_options();
  Spec s = make_spec(learner.name + "." + o.key, kind_of(o.get(defaults)), o.meaning, o.range);
  s.choices = o.choices;
  s.learner = learner.name;
  return s;
}

// The config key of a task's option; `task` names the task in range messages ("" for the key table).
Spec option_spec(const env::TaskOption& o, const std::string& task) {
  Spec s = make_spec("env." + o.key, kind_of(o.default_value), o.meaning, o.range);
  s.task_option = true;
  s.int_word = o.word;
  s.choices = o.choices;
  if (!task.empty()) s.range_note = " for " + task;
  return s;
}

std::vector<Spec> build_specs() {
  std::vector<Spec> v;
  // Top level.
  v.push_back(string_key(
      "algorithm", algo::learner_names(), [](const RunConfig& c) { return c.algorithm; },
      [](RunConfig& c, const std::string& s) { c.algorithm = s; }, "learning algorithm"));
  v.push_back(string_key(
      "topology", {}, [](const RunConfig& c) { return c.topology; },
      [](RunConfig& c, const std::string& s) { c.topology = s; },
      "communication graph: ring | dense | bipartite | file:PATH (edge list) | matrix:PATH (mixing matrix)"));
  v.push_back(string_key(
      "backend", {"in_process", "mpi"}, [](const RunConfig& c) { return c.backend; },
      [](RunConfig& c, const std::string& s) { c.backend = s; },
      "communication backend (mpi: one agent per process under mpirun, docs/mpi.md)"));
  v.push_back(float_key(
      "comm_timeout_seconds", above(0), [](RunConfig& c) { return &c.comm_timeout_seconds; },
      "mpi: longest wait for a neighbour's message before the run aborts"));
  v.push_back(float_key(
      "comm_spin_seconds", at_least(0), [](RunConfig& c) { return &c.comm_spin_seconds; },
      "mpi: a wait polls and yields the core this long, then sleeps between polls (0: sleeps at once; busy "
      "cores; docs/mpi.md); results do not depend on it"));
  {
    const Range unit{0.0, 1.0, false, true};  // [0, 1)
    v.push_back(float_key(
        "link_drop_rate", unit, [](RunConfig& c) { return &c.link_drop_rate; },
        "unreliable links: each learning message is lost with this probability (docs/mpi.md)"));
    v.push_back(int_key(
        "link_delay", at_least(0), [](RunConfig& c) { return &c.link_delay; },
        "unreliable links: learning messages arrive this many iterations late"));
    v.push_back(float_key(
        "link_delay_seconds", at_least(0), [](RunConfig& c) { return &c.link_delay_seconds; },
        "mpi: each learning message is held this many seconds at the sender (wall clock)"));
    v.push_back(float_key(
        "straggler_rate", unit, [](RunConfig& c) { return &c.straggler_rate; },
        "unreliable links: an agent skips an iteration with this probability"));
    v.push_back(int_key(
        "straggler_count", at_least(0), [](RunConfig& c) { return &c.straggler_count; },
        "unreliable links: only agents 0..K-1 straggle (0: every agent)"));
    v.push_back(float_key(
        "edge_down_rate", unit, [](RunConfig& c) { return &c.edge_down_rate; },
        "unreliable links: each edge is down for an iteration with this probability"));
  }
  v.push_back(string_key(
      "lossy_tracking", {"running_sum", "naive"}, [](const RunConfig& c) { return c.lossy_tracking; },
      [](RunConfig& c, const std::string& s) { c.lossy_tracking = s; },
      "gradient tracking under lost or late messages: running_sum (keeps the invariant) | naive"));
  v.push_back(string_key(
      "mpi_mode", {"sync", "async"}, [](const RunConfig& c) { return c.mpi_mode; },
      [](RunConfig& c, const std::string& s) { c.mpi_mode = s; },
      "mpi: sync (every round waits for every neighbour; bit-reproducible) | async (latest values, docs/mpi.md)"));
  v.push_back(int_key(
      "async_max_staleness", at_least(0), [](RunConfig& c) { return &c.async_max_staleness; },
      "mpi_mode = async: a neighbour's value mixed is at most this many iterations old"));
  v.push_back(int_key(
      "checkpoint_every", at_least(0), [](RunConfig& c) { return &c.checkpoint_every; },
      "save every agent's full state every K iterations into OUT/checkpoints (0: off)"));
  // 2, not 1: a job stopped between two agents' saves leaves them one checkpoint apart,
  // and --resume needs an iteration every agent still has.
  v.push_back(int_key(
      "checkpoint_keep", at_least(0), [](RunConfig& c) { return &c.checkpoint_keep; },
      "newest checkpoints kept per agent, older ones deleted after each save (0: keep all)"));
  {
    Spec s =
        make_spec("seed", Kind::kSeed, "master random seed (initial policy and every environment stream)", at_least(0));
    s.seed_ref = [](RunConfig& c) { return &c.problem.seed; };
    s.problem = true;
    v.push_back(s);
  }
  // The problem every learner faces (algo::ProblemSettings).
  const std::size_t first_problem_key = v.size() - 1;
  v.push_back(int_key(
      "iterations", at_least(1), [](RunConfig& c) { return &c.problem.iterations; },
      "T: training iterations after the initialisation step"));
  v.push_back(int_key(
      "threads", at_least(0), [](RunConfig& c) { return &c.problem.threads; },
      "worker threads over agents (0: all cores); results do not depend on it"));
  v.push_back(int_key(
      "horizon", at_least(1), [](RunConfig& c) { return &c.problem.horizon; }, "H: steps per trajectory"));
  v.push_back(float_key(
      "gamma", half_open_above(0, 1), [](RunConfig& c) { return &c.problem.gamma; }, "discount factor"));
  v.push_back(float_key(
      "peak_penalty", at_least(0), [](RunConfig& c) { return &c.problem.peak_penalty; },
      "M: penalty in Chat = C - M * 1[K < k]"));
  for (std::size_t k = first_problem_key; k < v.size(); ++k) v[k].problem = true;
  v.push_back(int_key(
      "eval_episodes", at_least(1), [](RunConfig& c) { return &c.eval_episodes; }, "episodes of the final evaluation"));
  // [env]
  v.push_back(string_key(
      "env.name", env::task_names(), [](const RunConfig& c) { return c.task.name; },
      [](RunConfig& c, const std::string& s) { c.task.name = s; }, "task"));
  // Every registered task's options, each leaf once (a leaf shared by tasks is one key).
  for (const auto& name : env::task_names())
    for (const auto& o : env::find_task(name).options)
      if (std::none_of(v.begin(), v.end(), [&](const Spec& s) { return s.key == "env." + o.key; }))
        v.push_back(option_spec(o, ""));
  // Every registered learner's options, in its [<name>] section.
  for (const auto& name : algo::learner_names()) {
    const algo::LearnerSpec& learner = algo::find_learner(name);
    for (const auto& o : learner.options) v.push_back(learner_option_spec(learner, o));
  }

  // Alias = last component, only when no other key shares it (checked, so a new key cannot break --set).
  for (auto& s : v) {
    const auto dot = s.key.rfind('.');
    if (dot == std::string::npos) continue;
    const std::string last = s.key.substr(dot + 1);
    const bool unique = std::count_if(v.begin(), v.end(), [&](const Spec& o) {
                          const auto d = o.key.rfind('.');
                          return (d == std::string::npos ? o.key : o.key.substr(d + 1)) == last;
                        }) == 1;
    if (unique) s.alias = last;
    // A task's key must stay reachable by its leaf: refuse a registered option that clashes.
    if (s.task_option && !unique)
      throw std::logic_error("config: " + s.key + " shares its last component with another key, so --set " + last +
                             " would be ambiguous; rename the task's option");
  }
  return v;
}

// Rebuilt when a task or a learner is registered later (a test's own), so its keys are known.
// Registration itself is not concurrent (env/registry.hpp); the lock covers parallel first use.
const std::vector<Spec>& specs() {
  static std::mutex mutex;
  static std::vector<Spec> table;
  static std::size_t tasks_seen = 0, learners_seen = 0;
  const std::lock_guard<std::mutex> lock(mutex);
  const std::size_t tasks = env::task_names().size(), learners = algo::learner_names().size();
  if (tasks != tasks_seen || learners != learners_seen) {
    table = build_specs();
    tasks_seen = tasks;
    learners_seen = learners;
  }
  return table;
}

bool is_learner_section(const std::string& name) {
  const auto names = algo::learner_names();
  return std::find(names.begin(), names.end(), name) != names.end();
}

const Spec* find_spec(const std::string& name, bool allow_alias) {
  for (const auto& s : specs())
    if (s.key == name || (allow_alias && !s.alias.empty() && s.alias == name)) return &s;
  // A problem setting in a learner's section, where files before ProblemSettings
  // had it ([depaint] horizon = 20): the top-level key.
  if (const auto dot = name.find('.'); dot != std::string::npos && is_learner_section(name.substr(0, dot)))
    for (const auto& s : specs())
      if (s.problem && s.key == name.substr(dot + 1)) return &s;
  return nullptr;
}

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

// " (did you mean depaint.beta?)" or "".
std::string suggestion(const std::string& name) {
  const auto dot = name.rfind('.');
  const std::string last = dot == std::string::npos ? name : name.substr(dot + 1);
  const Spec* best = nullptr;
  std::size_t best_d = std::numeric_limits<std::size_t>::max();
  for (const auto& s : specs()) {
    // A right leaf in the wrong place (e.g. `beta` at top level of the file) is the likeliest slip.
    if (s.alias == last || s.key == last) return " (did you mean " + s.key + "?)";
    for (const std::string& cand : {s.key, s.alias}) {
      if (cand.empty()) continue;
      const std::size_t d = std::min(edit_distance(name, cand), edit_distance(last, cand));
      if (d < best_d) best_d = d, best = &s;
    }
  }
  const std::size_t limit = std::max<std::size_t>(2, last.size() / 3);
  return best != nullptr && best_d <= limit ? " (did you mean " + best->key + "?)" : "";
}

// A value echoed back in an error, cut to a readable length.
std::string shortened(const std::string& raw) {
  constexpr std::size_t kMax = 64;
  std::string s;  // control characters shown escaped: an error message stays one line
  for (unsigned char ch : raw.substr(0, 4 * kMax)) {
    if (ch == '\n')
      s += "\\n";
    else if (ch == '\t')
      s += "\\t";
    else if (ch < 0x20 || ch == 0x7f)
      s += "\\x" + std::string(1, "0123456789abcdef"[ch >> 4]) + "0123456789abcdef"[ch & 15];
    else
      s += static_cast<char>(ch);
  }
  if (s.size() <= kMax) return s;
  return s.substr(0, kMax) + "... (" + std::to_string(raw.size()) + " characters)";
}

std::string quote(const std::string& s) {
  std::string out = "\"";
  for (unsigned char ch : s) {
    switch (ch) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      case '\r': out += "\\r"; break;
      default:
        if (ch < 0x20 || ch == 0x7f) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04X", ch);
          out += buf;
        } else {
          out += static_cast<char>(ch);
        }
    }
  }
  return out + "\"";
}

// A TOML float literal that reads back to the same bits.
std::string toml_float(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  std::string s = format_double(v);
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";  // "1" would read back as an integer
  return s;
}

std::string describe(const toml::node& node) {
  if (auto s = node.as_string()) return "string " + quote(shortened(s->get()));
  if (auto i = node.as_integer()) return "integer " + std::to_string(i->get());
  if (auto f = node.as_floating_point()) return "float " + toml_float(f->get());
  if (auto b = node.as_boolean()) return std::string("boolean ") + (b->get() ? "true" : "false");
  if (node.is_table()) return "a table";
  if (node.is_array()) return "an array";
  return "a date/time";
}

// The value of task option `key` in `config`: given, else the chosen task's default, else the first task's.
env::OptionValue option_value(const RunConfig& config, const std::string& key) {
  if (config.task.options.has(key)) return config.task.options.value(key);
  for (const auto& name : {config.task.name, env::tasks_with_option(key).front()}) {
    const env::TaskSpec* task = nullptr;
    try {
      task = &env::find_task(name);
    } catch (const std::invalid_argument&) {
      continue;
    }
    if (const env::TaskOption* o = task->option(key)) return o->default_value;
  }
  throw std::logic_error("config: no task has option " + key);
}

std::string value_text(const Spec& s, const RunConfig& config) {
  if (s.task_option) {
    const env::OptionValue v = option_value(config, s.key.substr(4));
    if (const double* d = std::get_if<double>(&v)) return toml_float(*d);
    return env::option_text(v);
  }
  if (!s.learner.empty()) {
    const algo::LearnerSpec& learner = algo::find_learner(s.learner);
    const algo::LearnerOption& o = *learner.option(s.key.substr(s.learner.size() + 1));
    // Another learner's key (config-keys lists every learner's): its default.
    const algo::LearnerValue v = o.get(s.learner == config.algorithm ? config.learner : learner.default_options());
    if (const int* i = std::get_if<int>(&v)) return std::to_string(*i);
    if (const double* d = std::get_if<double>(&v)) return toml_float(*d);
    if (const bool* b = std::get_if<bool>(&v)) return *b ? "true" : "false";
    return quote(std::get<std::string>(v));
  }
  RunConfig c = config;  // accessors hand out mutable pointers; work on a copy
  switch (s.kind) {
    case Kind::kInt: return std::to_string(*s.int_ref(c));
    case Kind::kSeed: return std::to_string(*s.seed_ref(c));
    case Kind::kFloat: return toml_float(*s.float_ref(c));
    case Kind::kBool: return *s.bool_ref(c) ? "true" : "false";
    case Kind::kString: return quote(s.get_string(c));
  }
  return "";
}

std::string type_text(const Spec& s) {
  switch (s.kind) {
    case Kind::kInt:
    case Kind::kSeed:
      return "integer " + range_text(s.range) + (!s.int_word.empty() ? " or \"" + s.int_word + "\"" : "");
    case Kind::kFloat: return s.range.unbounded() ? "float" : "float " + range_text(s.range);
    case Kind::kBool: return "boolean";
    case Kind::kString: {
      if (s.choices.empty()) return "string";
      std::string out = "string: ";
      for (std::size_t i = 0; i < s.choices.size(); ++i) out += (i ? " | " : "") + s.choices[i];
      return out;
    }
  }
  return "";
}

// Empty when valid, else why not.
std::string check_string(const Spec& s, const std::string& v) {
  if (!s.choices.empty()) {
    if (std::find(s.choices.begin(), s.choices.end(), v) != s.choices.end()) return "";
    return "unknown value " + quote(shortened(v)) + "; expected " + type_text(s).substr(8);
  }
  if (s.key == "topology") {
    if (v == "ring" || v == "dense" || v == "bipartite") return "";
    for (const char* prefix : {"file:", "matrix:"}) {
      const std::size_t n = std::strlen(prefix);
      if (v.compare(0, n, prefix) == 0) return v.size() > n ? "" : std::string(prefix) + " needs a path";
    }
    return "unknown topology " + quote(shortened(v)) + "; expected ring, dense, bipartite, file:PATH or matrix:PATH";
  }
  return "";
}

// A checked value of key `s`: Word when an integer key got its word.
struct Word {};
using Value = std::variant<long long, double, bool, std::string, Word>;

// Read `node` as a value of key `s`, type- and range-checked. `where` prefixes messages.
Value read_value(const Spec& s, const toml::node& node, const std::string& where) {
  auto fail = [&](const std::string& what) { return ConfigError(where + s.key + what); };
  switch (s.kind) {
    case Kind::kInt:
    case Kind::kSeed: {
      if (!s.int_word.empty() && node.as_string() && node.as_string()->get() == s.int_word) return Word{};
      auto i = node.as_integer();
      if (!i)
        throw fail(!s.int_word.empty() ? ": expected an integer or \"" + s.int_word + "\", got " + describe(node)
                                       : ": expected an integer, got " + describe(node));
      const long long v = i->get();
      if (!s.range.contains(static_cast<double>(v)))
        throw fail(" = " + std::to_string(v) + " is out of range " + range_text(s.range) + s.range_note);
      if (s.kind == Kind::kInt && v > INT_MAX)
        throw fail(" = " + std::to_string(v) + " is too large (at most " + std::to_string(INT_MAX) + ")");
      return v;  // for a seed the range guarantees v >= 0
    }
    case Kind::kFloat: {
      double v;
      if (auto f = node.as_floating_point())
        v = f->get();
      else if (auto i = node.as_integer())
        v = static_cast<double>(i->get());  // `beta = 1` means 1.0
      else
        throw fail(": expected a number, got " + describe(node));
      // Messages use the plain spelling (0, not 0.0): it matches what the user typed.
      if (!std::isfinite(v)) throw fail(" = " + format_double(v) + " is not finite");
      if (!s.range.contains(v))
        throw fail(" = " + format_double(v) + " is out of range " + range_text(s.range) + s.range_note);
      return v;
    }
    case Kind::kBool: {
      auto b = node.as_boolean();
      if (!b) throw fail(": expected a boolean (true or false), got " + describe(node));
      return b->get();
    }
    case Kind::kString: {
      auto str = node.as_string();
      if (!str) throw fail(": expected a string, got " + describe(node));
      const std::string problem = check_string(s, str->get());
      if (!problem.empty()) throw fail(": " + problem);
      return str->get();
    }
  }
  throw std::logic_error("config: unknown kind");
}

// Assign `node` to key `s` (neither a task's nor a learner's option) of `c`.
void assign(const Spec& s, const toml::node& node, RunConfig& c, const std::string& where) {
  const Value v = read_value(s, node, where);
  switch (s.kind) {
    case Kind::kInt: *s.int_ref(c) = static_cast<int>(std::get<long long>(v)); return;
    case Kind::kSeed: *s.seed_ref(c) = static_cast<std::uint64_t>(std::get<long long>(v)); return;
    case Kind::kFloat: *s.float_ref(c) = std::get<double>(v); return;
    case Kind::kBool: *s.bool_ref(c) = std::get<bool>(v); return;
    case Kind::kString: s.set_string(c, std::get<std::string>(v)); return;
  }
}

// The first line of resolved configs written before tasks owned their [env] keys:
// they list every task's keys, the other tasks' at their defaults (policy files,
// checkpoints and finished runs embed them).
constexpr std::string_view kLegacyResolvedHeader = "# DePAint run configuration (every key; see docs/config.md)\n";

// A task option met in the file or in --set, applied once env.name is final.
struct PendingOption {
  std::string key;  // leaf under [env]
  const toml::node* node;
  std::string where;
  bool from_legacy_file = false;  // from a file that starts with kLegacyResolvedHeader
};
// A learner's option met in the file or in --set, applied once `algorithm` is final.
struct PendingLearnerOption {
  const Spec* spec;
  const toml::node* node;
  std::string where;
};
// A key given for one team size only ([team_size.N] in a file, --set team_size.N.key=value):
// applied once the task, and so its number of agents, is known, unless a later --set gives
// the same key without a size.
struct SizedOption {
  int agents;
  const Spec* spec;
  const toml::node* node;
  std::string where;
  std::size_t order;  // position among every key given: the file's, then --set's
};
struct PendingOptions {
  std::vector<PendingOption> items;
  std::vector<PendingLearnerOption> learner_items;
  std::vector<SizedOption> sized;
  std::map<std::string, std::size_t> last_plain;  // key -> order of its last plain (size-free) value
  std::size_t next_order = 0;
  std::deque<toml::table> holders;  // --set values (file nodes live in the parsed file)
  bool legacy_file = false;
};

constexpr std::string_view kSizedSection = "team_size";

// "team_size.N.rest" split into N's text and rest (either may be empty); nullopt without the prefix.
struct SizedName {
  std::string size, key;
};
std::optional<SizedName> split_sized(const std::string& name) {
  const std::string prefix = std::string(kSizedSection) + ".";
  if (name.rfind(prefix, 0) != 0) return std::nullopt;
  const auto dot = name.find('.', prefix.size());
  if (dot == std::string::npos) return SizedName{name.substr(prefix.size()), ""};
  return SizedName{name.substr(prefix.size(), dot - prefix.size()), name.substr(dot + 1)};
}

// The error for a key of learner `owner`'s section in a run of `algorithm`.
ConfigError other_learners_key(const std::string& where, const std::string& key, const std::string& owner,
                               const std::string& algorithm) {
  return ConfigError(where + key + " belongs to algorithm = \"" + owner + "\", not \"" + algorithm +
                     "\" (this run's learner does not use it)");
}

// A legacy resolved file's key of another task is skipped when it holds that
// task's default (it was written, not chosen); any other value is still refused.
bool is_legacy_default(const PendingOption& p) {
  if (!p.from_legacy_file) return false;
  const auto owners = env::tasks_with_option(p.key);
  if (owners.empty()) return false;
  const env::TaskOption& o = *env::find_task(owners.front()).option(p.key);
  const toml::node& n = *p.node;
  if (std::holds_alternative<int>(o.default_value))
    return n.as_integer() && n.as_integer()->get() == std::get<int>(o.default_value);
  if (std::holds_alternative<bool>(o.default_value))
    return n.as_boolean() && n.as_boolean()->get() == std::get<bool>(o.default_value);
  if (const auto* s = std::get_if<std::string>(&o.default_value)) return n.as_string() && n.as_string()->get() == *s;
  return n.as_floating_point() && n.as_floating_point()->get() == std::get<double>(o.default_value);
}

// Apply the pending options to the chosen task: each must be one of its keys,
// in its range; then fill in the task's defaults and run its cross-key checks.
void resolve_task(RunConfig& c, const PendingOptions& pending) {
  const env::TaskSpec& task = env::find_task(c.task.name);  // env.name's choices are the registered names
  env::TaskOptions options;
  for (const auto& p : pending.items) {
    const env::TaskOption* o = task.option(p.key);
    if (o == nullptr && is_legacy_default(p)) continue;
    if (o == nullptr) {
      std::string owners;
      for (const auto& t : env::tasks_with_option(p.key)) owners += (owners.empty() ? "" : ", ") + t;
      throw ConfigError(p.where + "env." + p.key + " belongs to " + owners + ", not " + task.name);
    }
    const Value v = read_value(option_spec(*o, task.name), *p.node, p.where);
    if (std::holds_alternative<Word>(v))
      options.set(o->word_sets, true);
    else if (const auto* i = std::get_if<long long>(&v))
      options.set(o->key, static_cast<int>(*i));
    else if (const auto* d = std::get_if<double>(&v))
      options.set(o->key, *d);
    else if (const auto* t = std::get_if<std::string>(&v))
      options.set(o->key, *t);
    else
      options.set(o->key, std::get<bool>(v));
  }
  try {
    c.task.options = task.complete(options);
    task.validate(c.task.options);
  } catch (const std::invalid_argument& e) {
    throw ConfigError(e.what());
  }
}

std::string location(const std::string& source, const toml::node& node) {
  const auto& r = node.source();
  if (r.begin.line == 0) return source + ": ";
  return source + ":" + std::to_string(r.begin.line) + ": ";
}

// The learner's options: its defaults, then each key given for it. A key of
// another learner would be accepted and do nothing: refuse it, naming its owner
// (a legacy resolved file lists every learner's keys: written, not chosen).
void resolve_learner(RunConfig& c, const PendingOptions& pending) {
  const algo::LearnerSpec& learner = algo::find_learner(c.algorithm);  // algorithm's choices are the registered names
  c.learner = learner.default_options();
  for (const auto& p : pending.learner_items) {
    if (p.spec->learner != c.algorithm) {
      if (pending.legacy_file) continue;
      throw other_learners_key(p.where, p.spec->key, p.spec->learner, c.algorithm);
    }
    const Value v = read_value(*p.spec, *p.node, p.where);
    const algo::LearnerOption& o = *learner.option(p.spec->key.substr(learner.name.size() + 1));
    if (const auto* i = std::get_if<long long>(&v))
      o.set(c.learner, static_cast<int>(*i));
    else if (const auto* d = std::get_if<double>(&v))
      o.set(c.learner, *d);
    else if (const auto* b = std::get_if<bool>(&v))
      o.set(c.learner, *b);
    else
      o.set(c.learner, std::get<std::string>(v));
  }
}

// N of team_size.N, if `text` is one: a whole number of agents, at least 1.
std::optional<int> parsed_team_size(const std::string& text) {
  const bool digits = !text.empty() && text.size() <= 6 &&
                      std::all_of(text.begin(), text.end(), [](char ch) { return ch >= '0' && ch <= '9'; });
  if (!digits || std::stoi(text) < 1) return std::nullopt;
  return std::stoi(text);
}

int team_size_of(const std::string& text, const std::string& where) {
  if (const auto n = parsed_team_size(text)) return *n;
  throw ConfigError(where + ": expected a team size (a whole number of agents, at least 1), got \"" + shortened(text) +
                    "\"");
}

// A sized key may set anything but what decides the task and the learner.
void record_sized(const Spec& s, int agents, const toml::node* node, std::string where, PendingOptions& pending) {
  if (s.key == "env.name" || s.key == "algorithm")
    throw ConfigError(where + s.key + " cannot depend on the team size (" + std::string(kSizedSection) + "." +
                      std::to_string(agents) + ")");
  pending.sized.push_back({agents, &s, node, std::move(where), pending.next_order++});
}

void apply_sized_table(const toml::table& table, int agents, const std::string& prefix, const std::string& source,
                       PendingOptions& pending) {
  for (auto&& [k, node] : table) {
    const std::string key = prefix + std::string(k.str());
    if (const Spec* s = find_spec(key, false)) {
      record_sized(*s, agents, &node, location(source, node), pending);
      continue;
    }
    if (prefix.empty() && (key == "env" || is_learner_section(key))) {
      auto sub = node.as_table();
      if (!sub) throw ConfigError(location(source, node) + key + ": expected a table, got " + describe(node));
      apply_sized_table(*sub, agents, key + ".", source, pending);
      continue;
    }
    throw ConfigError(location(source, node) + std::string(kSizedSection) + "." + std::to_string(agents) +
                      ": unknown key " + key + suggestion(key));
  }
}

// The sized keys of this run's team size, once the task is resolved (which tells the size);
// a sized task option resolves the task again and must not change its size. Every sized
// learner key must be the run's learner's, whatever its size (as a plain one must).
void apply_sized(RunConfig& c, PendingOptions& pending) {
  if (pending.sized.empty()) return;
  const int agents = env::task_shape(c.task).num_agents;
  for (const auto& o : pending.sized) {
    if (!o.spec->learner.empty() && o.spec->learner != c.algorithm && !pending.legacy_file)
      throw other_learners_key(o.where, o.spec->key, o.spec->learner, c.algorithm);
    if (o.agents != agents) continue;
    const auto later = pending.last_plain.find(o.spec->key);
    if (later != pending.last_plain.end() && later->second > o.order) continue;  // given again without a size
    if (o.spec->task_option) {
      pending.items.push_back({o.spec->key.substr(4), o.node, o.where});
      resolve_task(c, pending);  // one at a time, so that the error names the key
      if (const int now = env::task_shape(c.task).num_agents; now != agents)
        throw ConfigError(o.where + o.spec->key + " for " + std::string(kSizedSection) + "." + std::to_string(agents) +
                          " changes the team size (to " + std::to_string(now) + ")");
    } else if (!o.spec->learner.empty()) {
      pending.learner_items.push_back({o.spec, o.node, o.where});
    } else {
      assign(*o.spec, *o.node, c, o.where);
    }
  }
}

// Walk the parsed file; every leaf must be a known key in its canonical place.
void apply_table(const toml::table& table, const std::string& prefix, const std::string& source, RunConfig& c,
                 PendingOptions& pending) {
  // [team_size.N] last: a file's sized value replaces its value without a size wherever
  // the two stand (the TOML reader gives a table's keys sorted, not in file order).
  const toml::node* sized = nullptr;
  for (auto&& [k, node] : table) {
    const std::string key = prefix + std::string(k.str());
    if (prefix.empty() && key == kSizedSection) {
      sized = &node;
      continue;
    }
    if (const Spec* s = find_spec(key, false)) {
      pending.last_plain[s->key] = pending.next_order++;
      if (s->task_option)
        pending.items.push_back({s->key.substr(4), &node, location(source, node), pending.legacy_file});
      else if (!s->learner.empty())
        pending.learner_items.push_back({s, &node, location(source, node)});
      else
        assign(*s, node, c, location(source, node));
      continue;
    }
    const bool is_section = prefix.empty() && (key == "env" || is_learner_section(key));
    if (is_section) {
      auto sub = node.as_table();
      if (!sub)
        throw ConfigError(location(source, node) + key + ": expected a table ([" + key + "]), got " + describe(node));
      apply_table(*sub, key + ".", source, c, pending);
      continue;
    }
    throw ConfigError(location(source, node) + "unknown key " + key + suggestion(key));
  }
  if (sized == nullptr) return;
  const auto* sizes = sized->as_table();
  if (!sizes)
    throw ConfigError(location(source, *sized) + std::string(kSizedSection) + ": expected tables [team_size.N], got " +
                      describe(*sized));
  for (auto&& [n, sub] : *sizes) {
    const std::string where = std::string(kSizedSection) + "." + std::string(n.str());
    const int agents = team_size_of(std::string(n.str()), location(source, sub) + where);
    const auto* keys = sub.as_table();
    if (!keys)
      throw ConfigError(location(source, sub) + where + ": expected a table ([" + where + "]), got " + describe(sub));
    apply_sized_table(*keys, agents, "", source, pending);
  }
}

// The key of "key=value" (full or alias) and the value text; for "team_size.N.key=value"
// the key's and, in `agents` if given, N (0 for a key without a size).
const Spec& override_key(const std::string& text, std::string& value, int* agents = nullptr) {
  const auto eq = text.find('=');
  auto trim = [](std::string s) {
    const auto b = s.find_first_not_of(" \t");
    const auto e = s.find_last_not_of(" \t");
    return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
  };
  if (eq == std::string::npos) throw ConfigError("--set " + shortened(text) + ": expected key=value");
  const std::string name = trim(text.substr(0, eq));
  value = trim(text.substr(eq + 1));
  if (name.empty()) throw ConfigError("--set " + shortened(text) + ": expected key=value");
  std::string key = name;
  if (agents != nullptr) *agents = 0;
  if (const auto sized = split_sized(name)) {
    const int n = team_size_of(sized->size, "--set " + shortened(text));
    if (sized->key.empty()) throw ConfigError("--set " + shortened(text) + ": expected team_size.N.key=value");
    key = sized->key;
    if (agents != nullptr) *agents = n;
  }
  const Spec* s = find_spec(key, true);
  if (s == nullptr) throw ConfigError("--set " + shortened(text) + ": unknown key " + shortened(key) + suggestion(key));
  return *s;
}

void apply_override(const std::string& text, RunConfig& c, PendingOptions& pending) {
  std::string value;
  int agents = 0;
  const Spec* s = &override_key(text, value, &agents);

  // Read the value as TOML (1, 0.5, true, "x"); anything that is not a single TOML
  // value (e.g. dense, file:graph.txt) is taken as a bare string.
  toml::table holder;
  bool parsed = false;
  if (!value.empty() && value.find('\n') == std::string::npos) {
    try {
      holder = toml::parse("v = " + value);
      parsed = holder.size() == 1 && holder.contains("v") && !holder["v"].is_table();
    } catch (const toml::parse_error&) {
      parsed = false;
    }
  }
  if (!parsed) {
    holder = toml::table{};
    holder.insert_or_assign("v", value);
  }
  const std::string where = "--set " + shortened(text) + ": ";
  if (agents > 0) {
    pending.holders.push_back(std::move(holder));
    record_sized(*s, agents, pending.holders.back().get("v"), where, pending);
    return;
  }
  pending.last_plain[s->key] = pending.next_order++;
  if (s->task_option) {
    pending.holders.push_back(std::move(holder));
    pending.items.push_back({s->key.substr(4), pending.holders.back().get("v"), where});
  } else if (!s->learner.empty()) {
    pending.holders.push_back(std::move(holder));
    pending.learner_items.push_back({s, pending.holders.back().get("v"), where});
  } else {
    assign(*s, *holder.get("v"), c, where);
  }
}

// Checks that involve more than one key; run once everything is applied.
void validate(const RunConfig& c) {
  const algo::LearnerSpec& learner = c.learner_spec();
  if (learner.check) {
    try {
      learner.check(c.learner_settings());
    } catch (const std::invalid_argument& e) {
      throw ConfigError(e.what());
    }
  }
  // Unreliable links and asynchronous MPI.
  const bool link_model = c.link_drop_rate > 0 || c.link_delay > 0 || c.straggler_rate > 0 || c.edge_down_rate > 0;
  if (c.mpi_mode == "async" && c.backend != "mpi")
    throw ConfigError(
        "mpi_mode = \"async\" needs backend = \"mpi\" (the in-process backend is synchronous by "
        "construction; use link_drop_rate, link_delay, straggler_rate, edge_down_rate to model a network)");
  if (c.mpi_mode != "async" && c.async_max_staleness != RunConfig{}.async_max_staleness)
    throw ConfigError("async_max_staleness applies to mpi_mode = \"async\" only (mpi_mode is \"" + c.mpi_mode + "\")");
  if (c.straggler_count > 0 && learner.link_model && c.straggler_count > env::task_shape(c.task).num_agents)
    throw ConfigError("straggler_count = " + std::to_string(c.straggler_count) + " exceeds the team's " +
                      std::to_string(env::task_shape(c.task).num_agents) + " agents");
  if (c.mpi_mode == "async" && c.link_delay > 0)
    throw ConfigError("link_delay = " + std::to_string(c.link_delay) +
                      " counts iterations of a clock the ranks share, "
                      "which mpi_mode = \"async\" does not have; use link_delay_seconds (docs/mpi.md)");
  if (c.link_delay_seconds > 0 && c.backend != "mpi")
    throw ConfigError(
        "link_delay_seconds needs backend = \"mpi\" (it holds messages for wall-clock time; the "
        "in-process backend counts delays in iterations: link_delay)");
  if (c.link_delay_seconds >= c.comm_timeout_seconds)
    throw ConfigError("link_delay_seconds = " + format_double(c.link_delay_seconds) +
                      " must be below comm_timeout_seconds = " + format_double(c.comm_timeout_seconds));
  if (link_model && !learner.link_model)
    throw ConfigError("link_drop_rate, link_delay, straggler_rate, edge_down_rate: algorithm = \"" + c.algorithm +
                      "\" does not train under the link model (" + learner.label +
                      (learner.needs_communicator ? " does not model it)" : " is centralized)"));
  if (link_model && c.checkpoint_every > 0)
    throw ConfigError(
        "checkpoint_every: checkpoints are not supported with the link model (link_drop_rate, "
        "link_delay, straggler_rate, edge_down_rate): messages in flight and running sums are not saved");
  // The task's own checks ran in resolve_task.
}

}  // namespace

RunConfig::RunConfig() : algorithm(algo::default_learner()), learner(algo::find_learner(algorithm).default_options()) {}

void RunConfig::choose_learner(const std::string& name) {
  learner = algo::find_learner(name).default_options();
  algorithm = name;
}

RunConfig parse_config(const std::string& toml_text, const std::string& source_name,
                       const std::vector<std::string>& overrides) {
  RunConfig config;
  toml::table table;
  try {
    table = toml::parse(toml_text, source_name);
  } catch (const toml::parse_error& e) {
    const auto& b = e.source().begin;
    throw ConfigError(source_name + ":" + std::to_string(b.line) + ":" + std::to_string(b.column) +
                      ": TOML syntax error: " + std::string(e.description()));
  }
  // `prey = "scripted"` beside `scripted_prey = false` in one file says two things;
  // which would win depends on key order, so refuse it (any task's word key alike).
  if (const auto* env = table["env"].as_table()) {
    for (const auto& name : env::task_names())
      for (const auto& o : env::find_task(name).options) {
        if (o.word.empty()) continue;
        const auto word = (*env)[o.key].value<std::string>();
        const auto flag = (*env)[o.word_sets].value<bool>();
        if (word && *word == o.word && flag && !*flag)
          throw ConfigError(source_name + ": env." + o.key + " = \"" + o.word + "\" contradicts env." + o.word_sets +
                            " = false");
      }
  }
  PendingOptions pending;
  pending.legacy_file = toml_text.rfind(kLegacyResolvedHeader, 0) == 0;
  apply_table(table, "", source_name, config, pending);
  for (const auto& o : overrides) apply_override(o, config, pending);
  resolve_task(config, pending);
  apply_sized(config, pending);
  resolve_learner(config, pending);
  validate(config);
  check_key_combinations(config);  // io/config_checks.cpp: the table of nonsense combinations
  check_footprint(config);         // before anything is allocated (io/footprint.hpp)
  return config;
}

namespace {
// The config that only the overrides of `key` make (the last one wins).
RunConfig applying_only(const std::vector<std::string>& overrides, const std::string& key) {
  RunConfig c;
  PendingOptions ignored;
  std::string value;
  for (const auto& o : overrides)
    if (override_key(o, value).key == key) apply_override(o, c, ignored);
  return c;
}
}  // namespace

std::string task_chosen_by(const std::vector<std::string>& overrides) {
  return applying_only(overrides, "env.name").task.name;
}

bool is_option_of_other_task(const std::string& override_text, const std::string& task_name) {
  std::string value;
  const Spec& s = override_key(override_text, value);
  return s.task_option && env::find_task(task_name).option(s.key.substr(4)) == nullptr;
}

std::string algorithm_in(const std::string& toml_text) {
  try {
    const toml::table t = toml::parse(toml_text);
    if (const auto a = t["algorithm"].value<std::string>()) return *a;
  } catch (const toml::parse_error&) {
    // not TOML: the default, as for a file without the key
  }
  return algo::default_learner();
}

env::TaskConfig saved_task_in(const std::string& toml_text) {
  env::TaskConfig task{"", {}};
  try {
    const toml::table t = toml::parse(toml_text);
    const toml::table* section = t["env"].as_table();
    if (section == nullptr) return task;
    for (const auto& [k, v] : *section) {
      const std::string key(k.str());
      if (key == "name") {
        task.name = v.value<std::string>().value_or("");
      } else if (const auto* i = v.as_integer(); i && i->get() >= INT_MIN && i->get() <= INT_MAX) {
        task.set(key, static_cast<int>(i->get()));
      } else if (const auto* f = v.as_floating_point()) {
        task.set(key, f->get());
      } else if (const auto* b = v.as_boolean()) {
        task.set(key, b->get());
      } else if (const auto* s = v.as_string()) {
        task.set(key, s->get());
      }
    }
  } catch (const toml::parse_error&) {
    // not TOML: no task, as for a file without [env]
  }
  return task;
}

bool is_file_key(const std::string& key) {
  if (const auto sized = split_sized(key))  // team_size.N.key: N a size, key a file key
    return parsed_team_size(sized->size) && find_spec(sized->key, false) != nullptr;
  return find_spec(key, false) != nullptr;
}

std::string algorithm_chosen_by(const std::vector<std::string>& overrides) {
  return applying_only(overrides, "algorithm").algorithm;
}

bool is_option_of_other_algorithm(const std::string& override_text, const std::string& algorithm) {
  std::string value;
  const std::string& owner = override_key(override_text, value).learner;
  return !owner.empty() && owner != algorithm;
}

RunConfig load_config(const std::string& path, const std::vector<std::string>& overrides) {
  if (path.empty()) return parse_config("", "(defaults)", overrides);
  std::string text;
  try {
    text = read_regular_file(path);  // a regular file, bounded
  } catch (const FileError& e) {
    throw ConfigError(std::string("config file: ") + e.what());
  }
  return parse_config(text, path, overrides);
}

std::string to_toml(const RunConfig& config) {
  std::ostringstream out;
  out << "# DePAint run configuration (every key; [env]: the chosen task's; see docs/config.md)\n";
  std::string section;
  const env::TaskSpec& task = env::find_task(config.task.name);
  for (const auto& s : specs()) {
    // [env] holds the chosen task's keys only, in the task's order, after env.name.
    if (s.task_option) continue;
    // Only the chosen learner's keys (and those every run has).
    if (!s.learner.empty() && s.learner != config.algorithm) continue;
    const auto dot = s.key.find('.');
    const std::string sec = dot == std::string::npos ? "" : s.key.substr(0, dot);
    const std::string leaf = dot == std::string::npos ? s.key : s.key.substr(dot + 1);
    if (sec != section) {
      out << "\n[" << sec << "]\n";
      section = sec;
    }
    out << leaf << " = " << value_text(s, config) << "  # " << s.meaning << "\n";
    if (s.key == "env.name")
      for (const auto& o : task.options)
        out << o.key << " = " << value_text(option_spec(o, task.name), config) << "  # " << o.meaning << "\n";
  }
  return out.str();
}

namespace {
// "section.key" -> "value" of a resolved config's TOML (every key is on its own line).
std::map<std::string, std::string> toml_values(const std::string& toml) {
  std::map<std::string, std::string> values;
  std::string section, line;
  std::istringstream in(toml);
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (line[0] == '[') {
      section = line.substr(1, line.find(']') - 1) + ".";
      continue;
    }
    const auto eq = line.find(" = ");
    if (eq == std::string::npos) continue;
    const auto comment = line.find("  # ", eq);
    values[section + line.substr(0, eq)] =
        line.substr(eq + 3, comment == std::string::npos ? std::string::npos : comment - eq - 3);
  }
  return values;
}
}  // namespace

std::vector<std::string> differing_keys(const RunConfig& a, const RunConfig& b) {
  const auto va = toml_values(to_toml(a));
  const auto vb = toml_values(to_toml(b));
  std::vector<std::string> keys;
  for (const auto& [key, value] : va) {
    const auto it = vb.find(key);
    if (it == vb.end() || it->second != value)
      keys.push_back(key + " (" + value + " vs " + (it == vb.end() ? "absent" : it->second) + ")");
  }
  for (const auto& [key, value] : vb)
    if (!va.count(key)) keys.push_back(key + " (absent vs " + value + ")");
  return keys;
}

std::vector<KeyDoc> config_reference() {
  std::vector<KeyDoc> docs;
  const RunConfig defaults;
  for (const auto& s : specs()) {
    std::string meaning = s.meaning;
    if (s.task_option) {  // which tasks have it, since each task has its own keys
      std::string owners;
      for (const auto& t : env::tasks_with_option(s.key.substr(4))) owners += (owners.empty() ? "" : ", ") + t;
      meaning += " [" + owners + "]";
    }
    docs.push_back({s.key, s.alias, type_text(s), value_text(s, defaults), meaning});
  }
  return docs;
}

}  // namespace depaint::io
