// A toy learner that lives outside src/ (tests only): random search over one
// linear softmax policy per agent. Registered by run_registered_learner_test.cpp
// (a C++ test binary) and by the test-only Python module _depaint_toy_learner
// (python_toy_learner.cpp), so that a learner no shared file names is trained,
// evaluated, recorded, swept and loaded from Python.
#pragma once

#include <vector>

#include "algo/learner.hpp"

namespace depaint::toy {

// Its [random_search] keys.
struct SearchOptions {
  int candidates = 3;       // episodes that score a candidate
  double step_size = 0.05;  // standard deviation of the perturbation
};

algo::LearnerSpec random_search_spec();
// The team's parameters before any search (one member per agent), as the learner starts from.
std::vector<float> random_search_initial(const algo::LearnerSettings& s);

}  // namespace depaint::toy
