#include "exp/sweep.hpp"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <ostream>
#include <sstream>

#include <toml++/toml.h>
#include <nlohmann/json.hpp>

#include "env/task.hpp"
#include "io/atomic_file.hpp"
#include "io/config.hpp"
#include "io/metrics.hpp"
#include "io/safe_files.hpp"

extern char** environ;

namespace depaint::exp {

namespace {

namespace fs = std::filesystem;
using io::ConfigError;

std::string where(const std::string& source, const toml::node& node) {
  const auto& r = node.source();
  return r.begin.line == 0 ? source + ": " : source + ":" + std::to_string(r.begin.line) + ": ";
}

std::string toml_string(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(c));
      out += buf;
    } else {
      out += c;
    }
  }
  return out + "\"";
}

// A TOML leaf as the VALUE of `--set key=VALUE`: typed so train reads it back as the same type
// (a quoted string stays a string even when it reads "true"; a float keeps a '.').
std::string value_text(const toml::node& node, const std::string& key, const std::string& loc) {
  if (auto s = node.as_string()) return toml_string(s->get());
  if (auto i = node.as_integer()) return std::to_string(i->get());
  if (auto b = node.as_boolean()) return b->get() ? "true" : "false";
  if (auto f = node.as_floating_point()) {
    std::string t = io::format_double(f->get());
    if (t.find_first_of(".eEn") == std::string::npos) t += ".0";  // 1.0 must not become the integer 1
    return t;
  }
  throw ConfigError(loc + key + ": expected a string, number or boolean (config keys take no arrays or dates)");
}

// A plain label for a scalar axis value (folder names, legends).
std::string scalar_label(const toml::node& node) {
  if (auto s = node.as_string()) return s->get();
  if (auto i = node.as_integer()) return std::to_string(i->get());
  if (auto b = node.as_boolean()) return b->get() ? "true" : "false";
  if (auto f = node.as_floating_point()) return io::format_double(f->get());
  return "";
}

// Every leaf of `table` as "prefix.key=value", in file order.
void flatten(const toml::table& table, const std::string& prefix, const std::string& source,
             std::vector<std::string>& out, std::vector<std::string>* locations) {
  for (auto&& [k, node] : table) {
    const std::string key = prefix + std::string(k.str());
    if (auto sub = node.as_table()) {
      flatten(*sub, key + ".", source, out, locations);
      continue;
    }
    out.push_back(key + "=" + value_text(node, key, where(source, node)));
    if (locations) locations->push_back(where(source, node));
  }
}

// A label that appears more than once among items[k].label (the smallest such, in
// byte order), or null: sorting views of the labels, O(n log n) (a 300 x 300 grid
// is 90 000 folder names).
template <class Items>
const std::string* first_repeated(const Items& items) {
  std::vector<const std::string*> labels;
  labels.reserve(items.size());
  for (const auto& item : items) labels.push_back(&item.label);
  std::sort(labels.begin(), labels.end(), [](const std::string* x, const std::string* y) { return *x < *y; });
  for (std::size_t k = 1; k < labels.size(); ++k)
    if (*labels[k] == *labels[k - 1]) return labels[k];
  return nullptr;
}

// Labels become folder names and gnuplot legends: keep them to a safe alphabet.
void check_label(const std::string& label, const std::string& what) {
  if (label.empty()) throw ConfigError(what + ": empty label");
  for (char c : label)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-' || c == '+' || c == '_'))
      throw ConfigError(what + ": label \"" + label + "\" may only use letters, digits and . - + _");
  if (label[0] == '.') throw ConfigError(what + ": label \"" + label + "\" must not start with '.'");
}

void check_keys(const toml::table& t, std::initializer_list<const char*> allowed, const std::string& source,
                const std::string& prefix) {
  for (auto&& [k, node] : t) {
    bool ok = false;
    for (const char* a : allowed) ok = ok || k.str() == a;
    if (!ok) {
      std::string list;
      for (const char* a : allowed) list += std::string(list.empty() ? "" : ", ") + a;
      throw ConfigError(where(source, node) + "unknown key " + prefix + std::string(k.str()) + " (known: " + list +
                        ")");
    }
  }
}

// One inline value {label = "...", set = {...}} of a [[sweep.setting]] or an axis.
AxisValue labelled_value(const toml::table& t, const std::string& source, const std::string& what) {
  check_keys(t, {"label", "set"}, source, what + ".");
  AxisValue v;
  auto label = t.get("label");
  if (label == nullptr || !label->is_string())
    throw ConfigError(where(source, t) + what + ".label: required, a string");
  v.label = label->as_string()->get();
  check_label(v.label, where(source, *label) + what + ".label");
  auto set = t.get("set");
  if (set == nullptr || !set->is_table())
    throw ConfigError(where(source, t) + what +
                      ".set: required, a table of config keys (e.g. set = { topology = \"ring\" })");
  flatten(*set->as_table(), "", source, v.overrides, nullptr);
  return v;
}

std::vector<std::string> string_list(const toml::node& node, const std::string& key, const std::string& source) {
  std::vector<std::string> out;
  if (auto s = node.as_string()) return {s->get()};
  auto arr = node.as_array();
  if (!arr) throw ConfigError(where(source, node) + key + ": expected a string or an array of strings");
  for (auto&& e : *arr) {
    if (!e.is_string()) throw ConfigError(where(source, e) + key + ": expected strings");
    out.push_back(e.as_string()->get());
  }
  return out;
}

io::RunConfig resolve(const std::vector<std::string>& overrides) { return io::load_config("", overrides); }

volatile sig_atomic_t g_stop = 0;
extern "C" void on_stop(int) { g_stop = 1; }

}  // namespace

SweepSpec parse_sweep(const std::string& toml_text, const std::string& source) {
  toml::table root;
  try {
    root = toml::parse(toml_text, source);
  } catch (const toml::parse_error& e) {
    const auto& b = e.source().begin;
    throw ConfigError(source + ":" + std::to_string(b.line) + ":" + std::to_string(b.column) +
                      ": TOML syntax error: " + std::string(e.description()));
  }
  SweepSpec spec;
  spec.source = source;
  auto sweep_node = root.get("sweep");
  if (sweep_node == nullptr) throw ConfigError(source + ": missing the [sweep] table (name, seeds, axes)");
  auto sweep = sweep_node->as_table();
  if (!sweep) throw ConfigError(where(source, *sweep_node) + "sweep: expected a table ([sweep])");
  check_keys(*sweep, {"name", "seeds", "setting", "axis", "match_budget", "match_cmix_budget", "report"}, source,
             "sweep.");

  auto name = sweep->get("name");
  if (name == nullptr || !name->is_string()) throw ConfigError(source + ": sweep.name: required, a string");
  spec.name = name->as_string()->get();
  check_label(spec.name, where(source, *name) + "sweep.name");

  spec.seeds = {0, 1, 2, 3, 4};
  if (auto seeds = sweep->get("seeds")) {
    auto arr = seeds->as_array();
    if (!arr || arr->empty())
      throw ConfigError(where(source, *seeds) + "sweep.seeds: expected a non-empty array of integers >= 0");
    spec.seeds.clear();
    for (auto&& e : *arr) {
      auto i = e.as_integer();
      if (!i || i->get() < 0) throw ConfigError(where(source, e) + "sweep.seeds: expected integers >= 0");
      for (auto s : spec.seeds)
        if (s == static_cast<std::uint64_t>(i->get()))
          throw ConfigError(where(source, e) + "sweep.seeds: seed " + std::to_string(s) + " appears twice");
      spec.seeds.push_back(static_cast<std::uint64_t>(i->get()));
    }
  }

  // match_cmix_budget: its name from when CMIX was the only other learner; the same switch.
  if (sweep->contains("match_budget") && sweep->contains("match_cmix_budget"))
    throw ConfigError(source + ": sweep.match_budget and sweep.match_cmix_budget are the same switch; give one");
  for (const char* key : {"match_budget", "match_cmix_budget"})
    if (auto m = sweep->get(key)) {
      if (!m->is_boolean()) throw ConfigError(where(source, *m) + "sweep." + key + ": expected true or false");
      spec.match_budget = m->as_boolean()->get();
    }

  auto tables_of = [&](const char* key) {
    std::vector<const toml::table*> out;
    auto node = sweep->get(key);
    if (node == nullptr) return out;
    auto arr = node->as_array();
    if (!arr)
      throw ConfigError(where(source, *node) + "sweep." + key + ": expected an array of tables ([[sweep." + key +
                        "]])");
    for (auto&& e : *arr) {
      if (!e.is_table())
        throw ConfigError(where(source, e) + "sweep." + key + ": expected tables ([[sweep." + key + "]])");
      out.push_back(e.as_table());
    }
    return out;
  };

  const auto settings = tables_of("setting");
  if (!settings.empty()) {
    Axis axis{"setting", {}};
    for (std::size_t k = 0; k < settings.size(); ++k)
      axis.values.push_back(labelled_value(*settings[k], source, "sweep.setting[" + std::to_string(k) + "]"));
    spec.axes.push_back(std::move(axis));
  }
  const auto axes = tables_of("axis");
  for (std::size_t a = 0; a < axes.size(); ++a) {
    const toml::table& t = *axes[a];
    const std::string what = "sweep.axis[" + std::to_string(a) + "]";
    check_keys(t, {"name", "key", "values", "labels"}, source, what + ".");
    Axis axis;
    auto nm = t.get("name");
    if (nm == nullptr || !nm->is_string()) throw ConfigError(where(source, t) + what + ".name: required, a string");
    axis.name = nm->as_string()->get();
    check_label(axis.name, where(source, *nm) + what + ".name");
    auto values = t.get("values");
    if (values == nullptr || !values->is_array() || values->as_array()->empty())
      throw ConfigError(where(source, t) + what + ".values: required, a non-empty array");
    const auto& arr = *values->as_array();
    auto key = t.get("key");
    std::vector<std::string> labels;
    if (auto l = t.get("labels")) {
      labels = string_list(*l, what + ".labels", source);
      if (labels.size() != arr.size())
        throw ConfigError(where(source, *l) + what + ".labels: " + std::to_string(labels.size()) + " labels for " +
                          std::to_string(arr.size()) + " values");
    }
    for (std::size_t k = 0; k < arr.size(); ++k) {
      const std::string vwhat = what + ".values[" + std::to_string(k) + "]";
      if (auto vt = arr[k].as_table()) {
        if (key != nullptr)
          throw ConfigError(where(source, *key) + what +
                            ".key: give either key with plain values or {label, set} values, not both");
        AxisValue v = labelled_value(*vt, source, vwhat);
        if (!labels.empty()) v.label = labels[k];
        axis.values.push_back(std::move(v));
        continue;
      }
      if (key == nullptr || !key->is_string())
        throw ConfigError(where(source, arr[k]) + vwhat + ": a plain value needs " + what +
                          ".key (the config key it sets)");
      const std::string k_name = key->as_string()->get();
      AxisValue v;
      v.label = labels.empty() ? scalar_label(arr[k]) : labels[k];
      v.overrides.push_back(k_name + "=" + value_text(arr[k], vwhat, where(source, arr[k])));
      axis.values.push_back(std::move(v));
    }
    for (const auto& v : axis.values) check_label(v.label, where(source, t) + what);
    spec.axes.push_back(std::move(axis));
  }
  if (spec.axes.empty()) throw ConfigError(source + ": sweep: give [[sweep.setting]] or [[sweep.axis]] (at least one)");
  for (std::size_t a = 0; a < spec.axes.size(); ++a) {
    for (std::size_t b = 0; b < a; ++b)
      if (spec.axes[a].name == spec.axes[b].name)
        throw ConfigError(source + ": sweep: two axes are named \"" + spec.axes[a].name + "\"");
    if (const std::string* twice = first_repeated(spec.axes[a].values))
      throw ConfigError(source + ": sweep axis " + spec.axes[a].name + ": label \"" + *twice + "\" appears twice");
  }

  // Report layout: defaults put the first axis in panels and the rest as curves.
  auto& rep = spec.report;
  rep.title = spec.name;
  bool layout_given = false;
  if (auto r = sweep->get("report")) {
    auto rt = r->as_table();
    if (!rt) throw ConfigError(where(source, *r) + "sweep.report: expected a table ([sweep.report])");
    check_keys(*rt, {"title", "panels", "curves", "common_budget", "scale_axis"}, source, "sweep.report.");
    if (auto t = rt->get("title")) {
      if (!t->is_string()) throw ConfigError(where(source, *t) + "sweep.report.title: expected a string");
      rep.title = t->as_string()->get();
    }
    if (auto p = rt->get("panels")) rep.panels = string_list(*p, "sweep.report.panels", source);
    if (auto c = rt->get("curves")) rep.curves = string_list(*c, "sweep.report.curves", source);
    layout_given = rt->contains("panels") || rt->contains("curves");
    if (auto cb = rt->get("common_budget")) {
      if (!cb->is_boolean())
        throw ConfigError(where(source, *cb) + "sweep.report.common_budget: expected true or false");
      rep.common_budget = cb->as_boolean()->get();
    }
    if (auto sa = rt->get("scale_axis")) {
      if (!sa->is_string())
        throw ConfigError(where(source, *sa) + "sweep.report.scale_axis: expected an axis name (a string)");
      rep.scale_axis = sa->as_string()->get();
      const Axis* axis = nullptr;
      for (const auto& a : spec.axes)
        if (a.name == rep.scale_axis) axis = &a;
      if (!axis)
        throw ConfigError(where(source, *sa) + "sweep.report.scale_axis: \"" + rep.scale_axis + "\" is not an axis");
      for (const auto& v : axis->values) {
        char* end = nullptr;
        const double x = std::strtod(v.label.c_str(), &end);
        if (v.label.empty() || *end != '\0' || !std::isfinite(x))
          throw ConfigError(where(source, *sa) + "sweep.report.scale_axis: axis \"" + rep.scale_axis +
                            "\" has the label \"" + v.label +
                            "\", which is not a number (its labels are its x values)");
      }
    }
  }
  if (!layout_given) {
    rep.panels.clear();
    rep.curves.clear();
    for (std::size_t a = 0; a < spec.axes.size(); ++a)
      (a == 0 && spec.axes.size() > 1 ? rep.panels : rep.curves).push_back(spec.axes[a].name);
  } else {
    std::vector<std::string> seen;
    for (const auto* list : {&rep.panels, &rep.curves})
      for (const auto& n : *list) {
        bool known = false;
        for (const auto& a : spec.axes) known = known || a.name == n;
        if (!known) throw ConfigError(source + ": sweep.report: \"" + n + "\" is not an axis");
        for (const auto& s : seen)
          if (s == n) throw ConfigError(source + ": sweep.report: axis \"" + n + "\" is listed twice");
        seen.push_back(n);
      }
    for (const auto& a : spec.axes) {
      bool listed = false;
      for (const auto& s : seen) listed = listed || s == a.name;
      if (!listed)
        throw ConfigError(source + ": sweep.report: axis \"" + a.name + "\" is in neither panels nor curves");
    }
  }

  // Everything else is the base config; check it now so a bad key is reported at its line.
  // (Walk `root` itself: a copied table loses the source lines the messages cite.)
  std::vector<std::string> locations;
  for (auto&& [k, node] : root) {
    if (k.str() == "sweep") continue;
    const std::string key(k.str());
    if (auto sub = node.as_table()) {
      flatten(*sub, key + ".", source, spec.base, &locations);
    } else {
      spec.base.push_back(key + "=" + value_text(node, key, where(source, node)));
      locations.push_back(where(source, node));
    }
  }
  // In the file, as in a config file, a key has one canonical place; short aliases are for `set`.
  const auto reference = io::config_reference();
  for (std::size_t k = 0; k < spec.base.size(); ++k) {
    const std::string key = spec.base[k].substr(0, spec.base[k].find('='));
    const bool canonical = io::is_file_key(key);
    std::string full;
    for (const auto& d : reference)
      if (!d.alias.empty() && d.alias == key) full = d.key;
    if (!canonical)
      throw ConfigError(locations[k] + "unknown key " + key +
                        (full.empty() ? std::string(" (see docs/config.md)") : " (did you mean " + full + "?)"));
  }
  try {
    // The base on its own, less the keys of a learner it does not choose (grid points may choose it).
    std::vector<std::string> own;
    const std::string base_algorithm = io::algorithm_chosen_by(spec.base);
    for (const auto& b : spec.base)
      if (!io::is_option_of_other_algorithm(b, base_algorithm)) own.push_back(b);
    resolve(own);
  } catch (const ConfigError& e) {
    std::string m = e.what();
    for (std::size_t k = 0; k < spec.base.size(); ++k) {
      const std::string prefix = "--set " + spec.base[k] + ": ";
      if (m.rfind(prefix, 0) == 0) throw ConfigError(locations[k] + spec.base[k] + ": " + m.substr(prefix.size()));
    }
    throw ConfigError(source + ": base config: " + m);
  }
  return spec;
}

SweepSpec load_sweep(const std::string& path) {
  std::string text;
  try {
    text = io::read_file(path);
  } catch (const std::exception& e) {
    throw ConfigError(std::string("cannot read sweep file: ") + e.what());
  }
  return parse_sweep(text, path);
}

std::vector<Point> expand(const SweepSpec& spec) {
  std::vector<Point> points{Point{}};
  for (const auto& axis : spec.axes) {
    std::vector<Point> next;
    for (const auto& p : points)
      for (const auto& v : axis.values) {
        Point q = p;
        q.label += (q.label.empty() ? "" : "_") + v.label;
        q.coords.emplace_back(axis.name, v.label);
        q.overrides.insert(q.overrides.end(), v.overrides.begin(), v.overrides.end());
        next.push_back(std::move(q));
      }
    points = std::move(next);
  }
  if (const std::string* twice = first_repeated(points))
    throw ConfigError(spec.source + ": two grid points share the folder name \"" + *twice +
                      "\"; make the labels distinct");
  return points;
}

std::vector<PlannedRun> plan_runs(const SweepSpec& spec, const PlanOptions& options) {
  std::vector<PlannedRun> runs;
  std::vector<std::string> stale;
  // A learner's key reaches only its runs; one that reaches no run would do nothing.
  std::vector<bool> base_used(spec.base.size(), false), extra_used(options.extra_overrides.size(), false);
  for (const Point& p : expand(spec)) {
    // Order: threads first (anything may override it), base, the point, the sweep's --set, the seed.
    std::vector<std::string> ov{"threads=" + std::to_string(options.threads_per_run)};
    io::RunConfig resolved;
    try {
      // The base's [env] keys are its task's: a run that picks another task (env.name in
      // its grid point or --set) keeps only those its own task also has (e.g. env.box).
      std::vector<std::string> all = spec.base;
      all.insert(all.end(), p.overrides.begin(), p.overrides.end());
      all.insert(all.end(), options.extra_overrides.begin(), options.extra_overrides.end());
      // Likewise a base's [depaint] or [cmix] keys reach only runs of that learner.
      const std::string run_task = io::task_chosen_by(all), run_algorithm = io::algorithm_chosen_by(all);
      for (std::size_t k = 0; k < spec.base.size(); ++k)
        if (!io::is_option_of_other_task(spec.base[k], run_task) &&
            !io::is_option_of_other_algorithm(spec.base[k], run_algorithm)) {
          ov.push_back(spec.base[k]);
          base_used[k] = true;
        }
      ov.insert(ov.end(), p.overrides.begin(), p.overrides.end());
      for (std::size_t k = 0; k < options.extra_overrides.size(); ++k)
        if (!io::is_option_of_other_algorithm(options.extra_overrides[k], run_algorithm)) {
          ov.push_back(options.extra_overrides[k]);
          extra_used[k] = true;
        }
      resolved = resolve(ov);
      const algo::LearnerSpec& learner = resolved.learner_spec();
      if (spec.match_budget && !learner.budget_of.empty()) {
        // Give this learner the iterations whose nominal env_steps (T+1 iterations with the
        // initialisation) equal those of learner `budget_of` at the same `iterations`
        // (DePAint logs n*B*H agent-environment steps per iteration, CMIX E*H joint steps).
        // The reference learner's settings as the sweep sets them for its runs (this run's config does not carry them).
        std::vector<std::string> as_reference;
        for (const auto& o : all)
          if (!io::is_option_of_other_task(o, run_task) && !io::is_option_of_other_algorithm(o, learner.budget_of))
            as_reference.push_back(o);
        as_reference.push_back("algorithm=" + learner.budget_of);
        const io::RunConfig reference = resolve(as_reference);
        const long long ref_steps =
            std::llround(reference.learner_spec().env_steps_per_iteration(reference.learner_settings()));
        const long long own_steps = std::llround(learner.env_steps_per_iteration(resolved.learner_settings()));
        const long long t = resolved.problem.iterations;
        const long long iters = (ref_steps * (t + 1) + own_steps - 1) / own_steps - 1;
        ov.push_back("iterations=" + std::to_string(iters));
        resolved = resolve(ov);
      }
    } catch (const ConfigError& e) {
      throw ConfigError(spec.source + ": setting " + p.label + ": " + e.what());
    } catch (const std::exception& e) {
      throw ConfigError(spec.source + ": setting " + p.label + ": " + e.what());
    }
    for (std::uint64_t seed : spec.seeds) {
      PlannedRun run;
      run.label = p.label;
      run.seed = seed;
      run.dir = (fs::path(options.out_dir) / p.label / ("seed" + std::to_string(seed))).string();
      run.overrides = ov;
      run.overrides.push_back("seed=" + std::to_string(seed));
      const fs::path dir(run.dir);
      std::error_code ec;
      if (fs::exists(dir / "summary.json", ec)) {
        io::RunConfig planned = resolved;
        planned.problem.seed = seed;
        try {
          io::RunConfig stored = io::load_config((dir / "config.toml").string(), {});
          stored.problem.threads = planned.problem.threads;       // results do not depend on it
          const auto keys = io::differing_keys(stored, planned);  // "key (stored vs planned)"
          std::string diff;
          for (const auto& k : keys) diff += (diff.empty() ? "" : ", ") + k;
          if (diff.empty())
            run.complete = true;
          else
            stale.push_back(run.dir + ": " + diff);
        } catch (const std::exception&) {
          run.complete = false;  // no readable config: not a finished run of ours, redo it
        }
      }
      runs.push_back(std::move(run));
    }
  }
  for (std::size_t k = 0; k < spec.base.size(); ++k)
    if (!base_used[k] && io::is_option_of_other_algorithm(spec.base[k], ""))  // "": true for any learner's key
      throw ConfigError(spec.source + ": base config: " + spec.base[k] +
                        ": no run of the sweep uses this learner's key");
  for (std::size_t k = 0; k < options.extra_overrides.size(); ++k)
    if (!extra_used[k])
      throw ConfigError("--set " + options.extra_overrides[k] + ": no run of the sweep uses this learner's key");
  if (!stale.empty()) {
    std::string m =
        "finished runs with a different configuration in the output folder (remove them or use another "
        "--out); key (stored vs planned):";
    for (std::size_t k = 0; k < stale.size() && k < 5; ++k) m += "\n  " + stale[k];
    if (stale.size() > 5) m += "\n  ... and " + std::to_string(stale.size() - 5) + " more";
    throw ConfigError(m);
  }
  return runs;
}

std::string manifest_json(const SweepSpec& spec, const std::vector<PlannedRun>& runs,
                          const std::vector<std::string>& extra_overrides) {
  nlohmann::json j;
  j["format"] = "depaint-sweep 1";
  j["name"] = spec.name;
  j["source"] = spec.source;
  j["seeds"] = spec.seeds;
  j["base"] = spec.base;
  j["extra_overrides"] = extra_overrides;
  j["match_budget"] = spec.match_budget;
  j["axes"] = nlohmann::json::array();
  for (const auto& a : spec.axes) {
    nlohmann::json labels = nlohmann::json::array();
    for (const auto& v : a.values) labels.push_back(v.label);
    j["axes"].push_back({{"name", a.name}, {"labels", labels}});
  }
  j["report"] = {{"title", spec.report.title},
                 {"panels", spec.report.panels},
                 {"curves", spec.report.curves},
                 {"common_budget", spec.report.common_budget},
                 {"scale_axis", spec.report.scale_axis}};
  j["points"] = nlohmann::json::array();
  for (const auto& p : expand(spec)) {
    nlohmann::json coords = nlohmann::json::object();
    for (const auto& [axis, label] : p.coords) coords[axis] = label;
    j["points"].push_back({{"label", p.label}, {"coords", coords}, {"overrides", p.overrides}});
  }
  j["runs"] = nlohmann::json::array();
  for (const auto& r : runs) {
    j["runs"].push_back({{"label", r.label},
                         {"seed", r.seed},
                         {"dir", r.label + "/seed" + std::to_string(r.seed)},
                         {"overrides", r.overrides}});
  }
  return j.dump(2) + "\n";
}

std::vector<std::string> train_arguments(const PlannedRun& run) {
  // --force: an unfinished run of the sweep is redone from scratch in its own folder.
  std::vector<std::string> args{"train", "--quiet", "--no-plot", "--force", "--out", run.dir};
  for (const auto& o : run.overrides) {
    args.push_back("--set");
    args.push_back(o);
  }
  return args;
}

ExecOutcome execute(const std::vector<PlannedRun>& runs, const ExecOptions& options) {
  ExecOutcome outcome;
  std::vector<std::size_t> todo;
  for (std::size_t k = 0; k < runs.size(); ++k)
    if (!runs[k].complete) todo.push_back(k);
  std::size_t done = runs.size() - todo.size();
  const std::size_t total = runs.size();
  const int jobs = std::max(1, options.jobs);

  struct sigaction act {
  }, old_int{}, old_term{};
  act.sa_handler = on_stop;
  sigemptyset(&act.sa_mask);
  act.sa_flags = 0;  // no SA_RESTART: waitpid must return so we notice
  g_stop = 0;
  sigaction(SIGINT, &act, &old_int);
  sigaction(SIGTERM, &act, &old_term);

  struct Child {
    std::size_t index;
    std::chrono::steady_clock::time_point start;
  };
  std::map<pid_t, Child> running;
  std::size_t next = 0;
  bool forwarded = false;
  auto say = [&](const std::string& line) {
    if (options.progress) *options.progress << line << std::endl;
  };
  auto launch = [&](std::size_t index) {
    const PlannedRun& run = runs[index];
    std::error_code ec;
    // A train still writing there (an orphan of a killed sweep) keeps its folder.
    if (const auto holder = io::folder_lock_holder(run.dir)) {
      outcome.failed.push_back(run.label + "/seed" + std::to_string(run.seed) + ": " + run.dir +
                               " is in use by another depaint run (pid " + *holder +
                               ", perhaps left running by a killed sweep); stop it, then run the sweep again");
      ++done;
      return;
    }
    fs::remove_all(run.dir, ec);  // a partial folder restarts from scratch
    fs::create_directories(run.dir, ec);
    if (ec) {
      outcome.failed.push_back(run.label + "/seed" + std::to_string(run.seed) + ": cannot create " + run.dir + ": " +
                               ec.message());
      ++done;
      return;
    }
    const std::string log = (fs::path(run.dir) / "train.log").string();
    std::vector<std::string> args = train_arguments(run);
    args.insert(args.begin(), options.exe);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
    pid_t pid = 0;
    const int rc = posix_spawn(&pid, options.exe.c_str(), &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0) {
      outcome.failed.push_back(run.label + "/seed" + std::to_string(run.seed) + ": cannot start " + options.exe + ": " +
                               std::strerror(rc));
      ++done;
      return;
    }
    ++outcome.launched;
    running[pid] = {index, std::chrono::steady_clock::now()};
  };

  while (true) {
    while (!g_stop && running.size() < static_cast<std::size_t>(jobs) && next < todo.size()) launch(todo[next++]);
    if (running.empty()) break;
    int status = 0;
    const pid_t pid = ::waitpid(-1, &status, 0);
    if (pid < 0) {
      if (errno != EINTR) break;  // ECHILD: nothing left to wait for
      if (g_stop && !forwarded) {
        for (const auto& [p, c] : running) ::kill(p, SIGTERM);  // train stops cleanly on SIGTERM
        forwarded = true;
      }
      continue;
    }
    auto it = running.find(pid);
    if (it == running.end()) continue;  // not one of ours
    const PlannedRun& run = runs[it->second.index];
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - it->second.start).count();
    running.erase(it);
    ++done;
    const std::string name = run.label + "/seed" + std::to_string(run.seed);
    char when[32];
    std::snprintf(when, sizeof when, " (%.1f s)", secs);
    const bool ok = WIFEXITED(status) && WEXITSTATUS(status) == 0 && fs::exists(fs::path(run.dir) / "summary.json");
    const std::string progress = "[" + std::to_string(done) + "/" + std::to_string(total) + "] ";
    if (ok) {
      ++outcome.succeeded;
      say(progress + "ok     " + name + when);
    } else if (g_stop) {
      say(progress + "stopped " + name + when);
    } else {
      std::string why = WIFEXITED(status)     ? "exit " + std::to_string(WEXITSTATUS(status))
                        : WIFSIGNALED(status) ? "killed by signal " + std::to_string(WTERMSIG(status))
                                              : "abnormal end";
      if (WIFEXITED(status) && WEXITSTATUS(status) == 0) why = "exit 0 but no summary.json";
      outcome.failed.push_back(name + ": " + why + " (log: " + (fs::path(run.dir) / "train.log").string() + ")");
      say(progress + "FAILED " + name + ": " + why + when + ", " + std::to_string(outcome.failed.size()) +
          " failure(s) so far");
    }
  }
  outcome.interrupted = g_stop != 0;
  sigaction(SIGINT, &old_int, nullptr);
  sigaction(SIGTERM, &old_term, nullptr);
  return outcome;
}

}  // namespace depaint::exp
