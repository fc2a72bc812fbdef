// Every hyper-parameter of the PPO-Lagrangian learners, MAPPO-L and IPPO-L
// (docs/baselines.md). Both read the same struct from their own section,
// [mappo_lagrangian] or [ippo_lagrangian]; the problem (horizon H, gamma, the
// peak penalty M, iterations, seed, threads) is algo::ProblemSettings.
//
// Leaf names differ from [depaint]'s and [cmix]'s on purpose: a --set alias is a
// key's last component only while no other key shares it, so reusing
// "gae_lambda" or "lambda_max" here would take those aliases away from DePAint.
#pragma once

namespace depaint::algo {

struct PpoLagrangianOptions {
  int rollouts = 32;               // E: parallel episodes per iteration (one batched task, every agent in each)
  int epochs = 5;                  // passes over the iteration's samples
  int minibatches = 4;             // minibatches per pass (the alive samples split evenly)
  double clip = 0.2;               // epsilon of the clipped ratio, r in [1 - eps, 1 + eps]
  double advantage_lambda = 0.95;  // GAE lambda of the reward and cost advantages
  double actor_lr = 5e-4;          // Adam, every actor
  double value_lr = 5e-4;          // Adam, every critic
  double multiplier_lr = 0.05;     // dual ascent step of each lambda_i
  double multiplier_init = 0.0;
  double multiplier_max = 100.0;       // lambda_i in [0, multiplier_max]; 0: [0, inf)
  double entropy_weight = 0.01;        // weight of the policies' mean entropy in the actor loss
  double max_grad_norm = 10.0;         // clip of each network's gradient L2 norm per minibatch (<= 0: off)
  int actor_hidden = 64;               // actor: o_i -> hidden -> hidden -> |A| (ReLU)
  int value_hidden = 64;               // critics: input -> hidden -> hidden -> heads (ReLU)
  bool fold_peak = true;               // cost uses Chat = C - M 1[K < k] as DePAint's; false: C only
  bool standardize_advantages = true;  // A^R and A^C each to mean 0, std 1 per agent over the batch
  bool eval_mode_actions = false;      // evaluation: sample | mode (most probable action)
};

}  // namespace depaint::algo
