// Tasks describe themselves: each task's own file declares a TaskSpec (its
// [env] options with defaults, ranges and meanings, its cross-key checks, its
// sizes without building a world, and how to build it); the registry maps the
// task's name to that spec. Built-in tasks are listed once in registry.cpp
// (one line each); anything else (a test's task) calls register_task, e.g.
// from a static initialiser in its own executable. Not thread-safe: register
// before any thread reads the registry.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "env/controller.hpp"
#include "env/task.hpp"

namespace depaint::env {

// One [env] key of a task. The type of `default_value` is the key's type.
struct TaskOption {
  std::string key;  // leaf under [env], e.g. "agents"; its --set alias when unique
  OptionValue default_value;
  OptionRange range;  // numbers only
  std::string meaning;
  // An integer key may instead take one word, which sets the boolean key
  // `word_sets` to true and leaves the integer as it was (env.prey = "scripted").
  std::string word, word_sets;
  std::vector<std::string> choices;  // a string key's allowed values
};

TaskOption int_option(std::string key, int default_value, OptionRange range, std::string meaning);
TaskOption float_option(std::string key, double default_value, OptionRange range, std::string meaning);
TaskOption bool_option(std::string key, bool default_value, std::string meaning);
// box, average_threshold and peak_threshold: the constraint keys every particle-world task shares.
std::vector<TaskOption> constraint_options();
// reward_mode = "dense" | "sparse" | "delayed" (default dense), the key every particle task has.
TaskOption reward_mode_option();
RewardMode reward_mode_of(const TaskOptions& complete_options);

// n slices of `size` rows each, learner i's at offset size * i (learners first in the state).
std::vector<ObservationSlice> consecutive_slices(int num_agents, int size);

struct TaskSpec {
  std::string name;  // env.name
  std::vector<TaskOption> options;
  // Checks across keys, given complete in-range options; throws std::invalid_argument naming the key.
  std::function<void(const TaskOptions&)> check;
  // Sizes and agent types from complete, valid options, without building a world.
  std::function<TaskShape(const TaskOptions&)> shape;
  // Build B copies from a complete, valid config (make_task's contract).
  std::function<std::unique_ptr<BatchedTask>(const TaskConfig&, int num_envs, std::uint64_t seed, std::uint64_t stream)>
      make;

  // Scripted teams for this task (env/controller.hpp), by name; may be empty.
  std::vector<ControllerSpec> controllers;
  const ControllerSpec* controller(const std::string& name) const;  // nullptr when the task has none of that name
  const TaskOption* option(const std::string& key) const;           // nullptr when the task has no such key
  // `given` plus the default of every key it lacks; a key the task does not have,
  // or a value of the wrong type, is a std::invalid_argument naming the key.
  TaskOptions complete(const TaskOptions& given) const;
  // Ranges, then `check`, on complete options; throws std::invalid_argument naming the key.
  void validate(const TaskOptions& complete_options) const;
};

// Add a task. Throws std::logic_error when the name is taken or a key it
// shares with another task has another type (a shared leaf is one [env] key).
void register_task(TaskSpec spec);
// The spec of a registered task; std::invalid_argument naming env.name otherwise.
const TaskSpec& find_task(const std::string& name);
// Every registered task, built-ins first, in registration order.
std::vector<std::string> task_names();
// Names of the tasks that have option `key`, in registration order (empty: no task has it).
std::vector<std::string> tasks_with_option(const std::string& key);

}  // namespace depaint::env
