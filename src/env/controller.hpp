// Scripted teams (reference points for the learners): a controller
// sees exactly what the learners' policies see, the global state the task
// observes (column b of a state_dim x B matrix), and chooses every learner's
// action in every copy. Memoryless: the same state gives the same actions.
// Tasks register their controllers in their TaskSpec (env/registry.hpp);
// `depaint eval --controller NAME` and `depaint report` run them.
#pragma once

#include <functional>
#include <memory>
#include <span>
#include <string>

#include <Eigen/Core>

namespace depaint::env {

class TaskOptions;

class Controller {
 public:
  virtual ~Controller() = default;
  // states: state_dim x B; actions: B x n row-major (n learners), entries in [0, the task's num_actions).
  virtual void choose(const Eigen::Ref<const Eigen::MatrixXf>& states, std::span<int> actions) = 0;
};

struct ControllerSpec {
  std::string name;     // --controller NAME
  std::string meaning;  // one line for --help and docs
  // Built from the task's complete, valid options.
  std::function<std::unique_ptr<Controller>(const TaskOptions&)> make;
  // Empty (or returning ""): it runs on every configuration of its task. Else why it cannot run
  // on these complete options (for instance a state without the velocities it reads): such a
  // configuration's reference teams leave it out, and asking for it is an error with that reason.
  std::function<std::string(const TaskOptions&)> unavailable_because;
};

// The discrete action (0:-x 1:+x 2:-y 3:+y 4:none) that pushes along the larger
// component of (dx, dy); `none` when both are within `dead_zone`.
int push_towards(double dx, double dy, double dead_zone);

// The controllers' one wall-avoiding rule: beyond `wall` on an axis (|x| or |y| > wall,
// x checked first, +x before -x) the action that pushes back inwards; else `action`.
int keep_off_walls(double x, double y, double wall, int action);

}  // namespace depaint::env
