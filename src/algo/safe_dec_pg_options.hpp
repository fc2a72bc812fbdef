// Every hyper-parameter of Safe Dec-PG (docs/baselines.md, "Safe Dec-PG"). The shared
// ones default to DePAint's values, so the two differ only in what the algorithms differ in.
#pragma once

#include "algo/depaint_options.hpp"

namespace depaint::algo {

struct SafeDecPgOptions {
  // T, H, gamma, M, the seed and the threads are the problem's (algo/problem.hpp).
  int trajectories = 10;            // B trajectories per agent per iteration
  double primal_rate = 3e-4;        // eta1: policy step along the tracked gradient (ascent), every iteration
  double dual_rate = 1e-3;          // eta2: multiplier step along the tracked dual gradient (descent)
  double dual_perturbation = 0.01;  // delta: the dual descends on L + (delta/2) lambda^2 (0: no perturbation)
  double value_rate = 1e-3;         // critics' Adam learning rate
  int value_epochs = 1;             // full-batch Adam steps per iteration for each critic
  Advantage estimator = Advantage::kReinforce;
  double trace_decay = 0.95;       // GAE lambda (estimator = gae)
  double step_clip = 1.0;          // element-wise clip of the tracked primal step (<= 0: off)
  double dual_step_clip = 100.0;   // clip of the tracked dual step (<= 0: off)
  double multiplier_init = 0.0;    // lambda^0
  double multiplier_max = 0.0;     // dual set [0, multiplier_max]; 0 = [0, inf)
  bool fold_peak = true;           // learn from Chat = C - M 1[K < k] as DePAint does; false: from C (the paper's)
  bool eval_mode_actions = false;  // final evaluation (and eval): most probable actions instead of draws
};

}  // namespace depaint::algo
