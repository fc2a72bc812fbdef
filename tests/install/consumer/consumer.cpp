// Builds a task from the installed headers and library and steps it.
#include <cstdio>
#include <vector>

#include "env/task.hpp"
#include "io/metrics.hpp"

int main() {
  using namespace depaint;
  env::TaskConfig config;
  config.set("agents", 3);
  auto task = env::make_task(config, 2, 7, 0);
  task->reset();
  env::StepOutput out;
  out.resize(task->num_envs(), task->num_agents());
  std::vector<int> actions(static_cast<std::size_t>(task->num_envs() * task->num_agents()), 1);
  double total = 0;
  for (int t = 0; t < 5; ++t) {
    task->step(actions.data(), out);
    for (double r : out.reward) total += r;
  }
  std::printf("consumer: %s, %d agents, reward after 5 steps %s\n", task->name().c_str(), task->num_agents(),
              io::format_double(total).c_str());
  return task->num_agents() == 3 ? 0 : 1;
}
