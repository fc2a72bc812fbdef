// DePAint's step_rule = natural (docs/algorithm.md): in round (b) each agent moves theta_i along
// its own clipped tracked direction g = clip(x_i^(t+1)) preconditioned by the Fisher of its own
// team copy on its own batch's states, s = (F + damping I)^(-1) g (algo/natural_gradient.hpp).
// Everything here is the agent's own: nothing new is exchanged and no state outlives the iteration.
#include <algorithm>
#include <cmath>

#include "algo/depaint.hpp"
#include "algo/depaint_agent.hpp"
#include "algo/work_pool.hpp"

namespace depaint::algo {

using Eigen::Index;

void Depaint::prepare_natural_step(Agent& a) const {
  const Index p = policy_net_.num_params();
  const Index samples = static_cast<Index>(problem_.horizon) * options_.batch;
  a.fisher.reserve(num_agents_);
  a.cg.reserve(num_agents_);
  for (int j = 0; j < num_agents_; ++j) {
    a.fisher.emplace_back(policy_net_, samples);
    a.cg.emplace_back(p);
  }
  a.natural_g = VectorXf::Zero(p * num_agents_);
  a.natural_step = VectorXf::Zero(p * num_agents_);
  a.natural_gs.assign(num_agents_, 0.0);
}

// Every local agent's step of this round: the members' blocks (independent, as F is block-diagonal)
// go to the pool as units of their own, then each agent scales its whole step in member order.
// natural_kl > 0: the trust-region length sqrt(2 kl / g^T s), times primal_lr / eta1 (eta1's
// schedule factor, and eta1_init / eta1 at the initialisation); natural_kl = 0: primal_lr * s.
void Depaint::natural_steps(double primal_lr) {
  const int n = num_agents_;
  const Index p = policy_net_.num_params();
  const Index cols = static_cast<Index>(problem_.horizon) * options_.batch;
  const float limit = static_cast<float>(options_.primal_clip);
  pool_->parallel_for(static_cast<int>(agents_.size()) * n, [&](int unit) {
    Agent& a = *agents_[static_cast<std::size_t>(unit / n)];
    const int j = unit % n;
    if (a.skipping) return;  // a straggler commits nothing this iteration
    auto g = a.natural_g.segment(j * p, p);
    const auto x = a.x_next.segment(j * p, p);
    if (limit > 0)
      g = x.cwiseMax(-limit).cwiseMin(limit);
    else
      g = x;
    const float* theta = a.theta.data() + j * p;
    const auto states = a.batch.states.leftCols(cols);
    a.fisher[j].linearise(theta, states, a.batch.alive.data());
    a.natural_gs[j] = damped_fisher_solve<float>(a.fisher[j], theta, states, g.data(), a.natural_step.data() + j * p,
                                                 options_.natural_damping, options_.natural_cg_iterations, a.cg[j]);
  });
  for (auto& agent : agents_) {
    Agent& a = *agent;
    if (a.skipping) continue;
    double gs = 0;
    for (int j = 0; j < n; ++j) gs += a.natural_gs[j];
    double scale = primal_lr;
    if (options_.natural_kl > 0) {
      const double factor = options_.eta1 > 0 ? primal_lr / options_.eta1 : 0.0;
      scale = gs > 0 ? factor * std::sqrt(2.0 * options_.natural_kl / gs) : 0.0;
    }
    a.natural_step *= static_cast<float>(scale);
  }
}

}  // namespace depaint::algo
