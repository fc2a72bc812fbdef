// Every hyper-parameter of CMIX, the centralized baseline (docs/cmix.md).
// Defaults are the spec's (the CMIX paper's and its public code's values).
// The problem itself (horizon H, the discount of the constraints, the peak
// penalty M of the logged violation, iterations, seed) is algo::ProblemSettings,
// the same for every learner.
#pragma once

namespace depaint::algo {

// K = 1 + n (one component per agent's average constraint) or K = 2 (one for the
// team's summed utility and thresholds).
enum class CmixConstraints { kPerAgent, kTeam };
enum class CmixOptimizer { kRmsProp, kAdam };

struct CmixOptions {
  int episodes = 10;              // parallel episodes per iteration (DePAint's B)
  int updates_per_iteration = 4;  // gradient updates after each iteration's episodes
  int minibatch = 64;             // transitions per update
  int buffer_size = 50000;        // replay capacity, transitions
  int hidden = 64;                // agent Q network: o_i -> hidden ReLU -> K x |A|
  int mixer_embed = 32;           // E
  int hyper_hidden = 64;          // hidden layer of the hyper-networks Hw1, Hw2
  CmixConstraints constraints = CmixConstraints::kPerAgent;
  CmixOptimizer optimizer = CmixOptimizer::kRmsProp;
  double lr = 5e-4;
  double rms_alpha = 0.99;
  double rms_eps = 1e-5;
  double grad_clip = 10.0;    // global L2 norm clip of the gradient (<= 0: off)
  double discount = 0.99;     // TD discount of the Q targets
  int target_interval = 200;  // updates between target-network copies
  double epsilon_start = 1.0;
  double epsilon_end = 0.01;
  double epsilon_fraction = 0.9;  // share of the iterations over which epsilon decays
  double td_alpha = 0.1;          // TD-loss weight where the TD error Qtot - y is >= 0
  double loss_beta = 1e-3;        // gap-loss weight
  double peak_weight = 10.0;      // P: subtracted from every component per peak violation
  double delta_tau = 0.999;       // running estimate of the achievable reward
  double delta_init = -1.0;
};

}  // namespace depaint::algo
