// Recorded rollouts: the JSON Lines file reads back to the same numbers, the
// recorded actions replayed from the recorded first state reproduce every
// recorded position and reward, the episodes are the ones eval scores, and a
// broken file is rejected naming the file, line and key.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "algo/depaint.hpp"
#include "algo/depaint_options.hpp"
#include "env/cooperative_navigation.hpp"
#include "env/predator_prey.hpp"
#include "io/config.hpp"
#include "viz/rollout.hpp"

namespace {

using namespace depaint;

io::RunConfig small_config(const std::vector<std::string>& overrides) {
  std::vector<std::string> all = {"horizon=12", "seed=5"};
  all.insert(all.end(), overrides.begin(), overrides.end());
  return io::parse_config("", "test", all);
}

viz::Rollout record(const io::RunConfig& c, int episodes, std::uint64_t seed = 9) {
  return viz::record_rollout(c, viz::untrained_team(c), episodes, seed, "random");
}

void expect_same_state(const viz::WorldState& a, const viz::WorldState& b) {
  EXPECT_EQ(a.pos, b.pos);
  EXPECT_EQ(a.vel, b.vel);
  EXPECT_EQ(a.landmarks, b.landmarks);
}

TEST(VizRollout, JsonLinesRoundTripGivesTheSameNumbersAndBytes) {
  viz::Rollout r = record(small_config({"agents=3"}), 3);
  // JSON has no inf: the writer must keep it anyway.
  r.episodes[0].steps[0].utility[1] = std::numeric_limits<double>::infinity();
  const std::string text = viz::to_jsonl(r);
  const viz::Rollout back = viz::parse_jsonl(text, "mem.jsonl");

  EXPECT_EQ(back.header.task, "cooperative_navigation");
  EXPECT_EQ(back.header.num_agents, 3);
  EXPECT_EQ(back.header.bodies.size(), 3u);
  EXPECT_EQ(back.header.landmark_sizes, r.header.landmark_sizes);
  EXPECT_EQ(back.header.peak_thresholds, r.header.peak_thresholds);
  EXPECT_EQ(back.header.horizon, 12);
  EXPECT_EQ(back.header.seed, 9u);
  EXPECT_EQ(back.header.config_toml, r.header.config_toml);
  ASSERT_EQ(back.episodes.size(), 3u);
  for (std::size_t e = 0; e < 3; ++e) {
    const auto& a = r.episodes[e];
    const auto& b = back.episodes[e];
    expect_same_state(a.initial, b.initial);
    ASSERT_EQ(a.steps.size(), b.steps.size());
    for (std::size_t t = 0; t < a.steps.size(); ++t) {
      const auto& sa = a.steps[t];
      const auto& sb = b.steps[t];
      EXPECT_EQ(sa.action, sb.action);
      EXPECT_EQ(sa.prob, sb.prob);
      EXPECT_EQ(sa.reward, sb.reward);
      EXPECT_EQ(sa.utility, sb.utility);
      EXPECT_EQ(sa.peak_margin, sb.peak_margin);
      EXPECT_EQ(sa.agent_done, sb.agent_done);
      EXPECT_EQ(sa.episode_done, sb.episode_done);
      EXPECT_EQ(sa.truncated, sb.truncated);
      EXPECT_EQ(sa.capture_count, sb.capture_count);
      expect_same_state(sa.state, sb.state);
    }
  }
  EXPECT_TRUE(std::isinf(back.episodes[0].steps[0].utility[1]));
  EXPECT_EQ(viz::to_jsonl(back), text);
}

TEST(VizRollout, EveryStepRecordsProbabilitiesThatSumToOneAndEpisodesEndOnce) {
  const viz::Rollout r = record(small_config({"agents=3"}), 4);
  for (const auto& ep : r.episodes) {
    ASSERT_FALSE(ep.steps.empty());
    for (std::size_t t = 0; t < ep.steps.size(); ++t) {
      for (const auto& p : ep.steps[t].prob) {
        double sum = 0;
        for (double x : p) sum += x;
        EXPECT_NEAR(sum, 1.0, 1e-5);
      }
      const bool last = t + 1 == ep.steps.size();
      EXPECT_EQ(ep.steps[t].episode_done || ep.steps[t].truncated, last) << "step " << t;
    }
    EXPECT_TRUE(ep.steps.back().episode_done || ep.steps.size() == 12u);
  }
}

TEST(VizRollout, ReplayingCooperativeNavigationFromTheRecordedStartReproducesItExactly) {
  const io::RunConfig c = small_config({"agents=3", "horizon=30"});
  const viz::Rollout r = viz::parse_jsonl(viz::to_jsonl(record(c, 2)), "mem.jsonl");
  for (const auto& ep : r.episodes) {
    env::CooperativeNavigation task(c.task, 1, 77, 3);  // a different random start, overwritten below
    for (int i = 0; i < 3; ++i) {
      task.set_agent(0, i, ep.initial.pos[i][0], ep.initial.pos[i][1], ep.initial.vel[i][0], ep.initial.vel[i][1]);
      task.set_landmark(0, i, ep.initial.landmarks[i][0], ep.initial.landmarks[i][1]);
    }
    env::StepOutput out;
    for (const auto& s : ep.steps) {
      task.step(s.action.data(), out);
      for (int i = 0; i < 3; ++i) {
        const auto p = task.agent_position(0, i);
        const auto v = task.agent_velocity(0, i);
        EXPECT_EQ(p[0], s.state.pos[i][0]);
        EXPECT_EQ(p[1], s.state.pos[i][1]);
        EXPECT_EQ(v[0], s.state.vel[i][0]);
        EXPECT_EQ(v[1], s.state.vel[i][1]);
        EXPECT_EQ(task.landmark_position(0, i), s.state.landmarks[i]);
        EXPECT_EQ(out.reward[i], s.reward[i]);
        EXPECT_EQ(out.utility[i], s.utility[i]);
        EXPECT_EQ(out.peak_margin[i], s.peak_margin[i]);
        EXPECT_EQ(out.agent_done[i], s.agent_done[i]);
      }
      EXPECT_EQ(out.episode_done[0] != 0, s.episode_done);
    }
  }
}

TEST(VizRollout, ReplayingPredatorPreyWithScriptedPreyReproducesItExactly) {
  // The literal task, and the pursuit options (inner prey wall, shaped reward).
  for (const bool pursuit : {false, true}) {
    SCOPED_TRACE(pursuit ? "pursuit" : "literal");
    std::vector<std::string> keys = {"env.name=predator_prey", "predators=2", "prey=1", "scripted_prey=true"};
    if (pursuit) keys.insert(keys.end(), {"scripted_prey_inset=0.3", "pursuit_shaping=1"});
    const io::RunConfig c = small_config(keys);
    const viz::Rollout r = viz::parse_jsonl(viz::to_jsonl(record(c, 2)), "mem.jsonl");
    EXPECT_EQ(r.header.prey_wall, pursuit ? 0.7 : 0.0);
    ASSERT_EQ(r.header.num_agents, 2);
    ASSERT_EQ(r.header.bodies.size(), 3u);
    EXPECT_EQ(r.header.bodies[0].type, "predator");
    EXPECT_EQ(r.header.bodies[2].type, "prey");
    EXPECT_FALSE(r.header.bodies[2].learner);
    EXPECT_TRUE(r.header.landmark_sizes.empty());
    for (const auto& ep : r.episodes) {
      env::PredatorPrey task(c.task, 1, 123, 4);
      for (int e = 0; e < 3; ++e)
        task.set_body(0, e, ep.initial.pos[e][0], ep.initial.pos[e][1], ep.initial.vel[e][0], ep.initial.vel[e][1]);
      env::StepOutput out;
      for (const auto& s : ep.steps) {
        task.step(s.action.data(), out);
        for (int e = 0; e < 3; ++e) {
          EXPECT_EQ(task.body_position(0, e), s.state.pos[e]);
          EXPECT_EQ(task.body_velocity(0, e), s.state.vel[e]);
        }
        for (int i = 0; i < 2; ++i) EXPECT_EQ(out.reward[i], s.reward[i]);
        EXPECT_EQ(out.figures[0], s.capture_count);
      }
    }
  }
}

// Every body's physics is in the header, so a replay needs nothing else (spec: simple_tag's bodies).
TEST(VizRollout, HeaderCarriesEachBodysMassForceScaleAndSpeedClamp) {
  const auto config = depaint::io::load_config("", {"env.name=predator_prey", "predators=2", "prey=1", "horizon=3"});
  const auto r = depaint::viz::record_rollout(config, depaint::viz::untrained_team(config), 1, 3, "untrained");
  ASSERT_EQ(r.header.bodies.size(), 3u);
  for (int e : {0, 1}) {
    EXPECT_EQ(r.header.bodies[e].accel, 3.0);
    EXPECT_EQ(r.header.bodies[e].max_speed, 1.0);
    EXPECT_EQ(r.header.bodies[e].mass, 1.0);
  }
  EXPECT_EQ(r.header.bodies[2].accel, 4.0);
  EXPECT_EQ(r.header.bodies[2].max_speed, 1.3);
  const auto back = depaint::viz::parse_jsonl(depaint::viz::to_jsonl(r), "t.jsonl");
  EXPECT_EQ(back.header.bodies[2].max_speed, 1.3);
  EXPECT_EQ(back.header.bodies[0].accel, 3.0);
  const auto coop = depaint::io::load_config("", {"agents=2", "horizon=2"});
  const auto c = depaint::viz::record_rollout(coop, depaint::viz::untrained_team(coop), 1, 3, "untrained");
  EXPECT_EQ(c.header.bodies[0].accel, 5.0);      // the default sensitivity
  EXPECT_EQ(c.header.bodies[0].max_speed, 0.0);  // no clamp
}

TEST(VizRollout, RecordsTheEpisodesEvalScores) {
  const io::RunConfig c = small_config({"agents=3"});
  const auto team = viz::untrained_team(c);
  const viz::Rollout r = viz::record_rollout(c, team, 6, 42, "random");
  double mean = 0;
  for (const auto& ep : r.episodes) mean += viz::team_return(ep, ep.steps.size()) / 6;
  const auto eval = algo::evaluate_team(c.task, c.problem, c.options<depaint::algo::DepaintOptions>(), team, 6, 42);
  EXPECT_NEAR(mean, eval.objective_return, 1e-9 * (1 + std::abs(mean)));
}

TEST(VizRollout, RecordsTheEpisodesEvalScoresWithModeActionsToo) {
  const io::RunConfig sampled = small_config({"agents=3"});
  const io::RunConfig mode = small_config({"agents=3", "eval_actions=mode"});
  const auto team = viz::untrained_team(sampled);
  auto rollout_mean = [&](const io::RunConfig& c) {
    const viz::Rollout r = viz::record_rollout(c, team, 6, 42, "random");
    double mean = 0;
    for (const auto& ep : r.episodes) mean += viz::team_return(ep, ep.steps.size()) / 6;
    return mean;
  };
  const double m = rollout_mean(mode);
  EXPECT_NEAR(m,
              algo::evaluate_team(mode.task, mode.problem, mode.options<depaint::algo::DepaintOptions>(), team, 6, 42)
                  .objective_return,
              1e-9 * (1 + std::abs(m)));
  EXPECT_NE(m, rollout_mean(sampled));
}

TEST(VizRollout, UntrainedTeamIsOneSharedStartDrawnFromTheSeed) {
  const auto a = viz::untrained_team(small_config({"agents=3"}));
  ASSERT_EQ(a.size(), 3u);
  EXPECT_EQ(a[0], a[1]);
  EXPECT_EQ(a[0], a[2]);
  EXPECT_EQ(a, viz::untrained_team(small_config({"agents=3"})));
  EXPECT_NE(a[0], viz::untrained_team(small_config({"agents=3", "seed=6"}))[0]);
}

TEST(VizRollout, ATeamOfAnotherSizeIsRejected) {
  const auto three = viz::untrained_team(small_config({"agents=3"}));
  EXPECT_THROW(viz::record_rollout(small_config({"agents=4"}), three, 1, 0, "x"), viz::RolloutError);
}

void expect_error(const std::string& text, const std::string& needle) {
  try {
    viz::parse_jsonl(text, "bad.jsonl");
    ADD_FAILURE() << "no error for: " << text.substr(0, 200);
  } catch (const viz::RolloutError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("bad.jsonl"), std::string::npos) << e.what();
  }
}

TEST(VizRollout, MalformedFilesAreRejectedNamingTheFileLineAndKey) {
  const std::string good = viz::to_jsonl(record(small_config({"agents=2", "horizon=3"}), 1));
  const auto first_nl = good.find('\n');
  const auto second_nl = good.find('\n', first_nl + 1);
  expect_error("", "empty");
  expect_error("not json\n", "bad.jsonl:1: not valid JSON");
  expect_error(good.substr(second_nl + 1), "first line must be the header");
  expect_error(good.substr(0, good.rfind('\n', good.size() - 2) + 1), "truncated");
  std::string no_reward = good;
  const auto at = no_reward.find("\"reward\"");
  no_reward.replace(at, 8, "\"rewarx\"");
  expect_error(no_reward, "missing key 'reward'");
  std::string bad_action = good;
  bad_action.replace(bad_action.find("\"action\":[") + 10, 1, "7");
  expect_error(bad_action, "bad.jsonl:3: key 'action'");
  std::string bad_version = good;
  bad_version.replace(bad_version.find("\"version\":1"), 11, "\"version\":9");
  expect_error(bad_version, "unsupported version 9");
  std::string bad_wall = good;
  bad_wall.replace(bad_wall.find("\"box\":"), 6, "\"prey_wall\":5,\"box\":");
  expect_error(bad_wall, "key 'prey_wall' must be in [0, box]");
  EXPECT_THROW(viz::read_rollout("/nonexistent/dir/r.jsonl"), viz::RolloutError);
}

// Replaces the value of the first "key": in text (up to the next ',' or '}' or ']').
std::string with_value(std::string text, const std::string& key, const std::string& value) {
  const auto at = text.find("\"" + key + "\":");
  EXPECT_NE(at, std::string::npos) << key;
  const auto from = at + key.size() + 3;
  const auto to = text.find_first_of(",}]", text[from] == '[' ? from + 1 : from);
  text.replace(from, to - from, value);
  return text;
}

// Every number the reader takes is checked, none wraps, none
// escapes as a raw json exception.
TEST(VizRollout, HeaderNumbersOutOfRangeAreRefusedNamingTheKey) {
  const std::string good = viz::to_jsonl(record(small_config({"agents=2", "horizon=3"}), 1));
  EXPECT_NO_THROW(viz::parse_jsonl(good, "bad.jsonl"));
  expect_error(with_value(good, "version", "4294967297"), "bad.jsonl:1: key 'version'");
  expect_error(with_value(good, "box", "-1"), "key 'box' must be in (0, 1e6]");
  expect_error(with_value(good, "box", "\"nan\""), "key 'box'");
  expect_error(with_value(good, "box", "1e309"), "bad.jsonl:1: not valid JSON");
  expect_error(with_value(good, "goal_radius", "1e300"), "key 'goal_radius'");
  expect_error(with_value(good, "goal_radius", "\"inf\""), "key 'goal_radius'");
  expect_error(with_value(good, "size", "\"nan\""), "key 'bodies.size'");
  expect_error(with_value(good, "size", "0"), "key 'bodies.size'");
  expect_error(with_value(good, "size", "1000"), "key 'bodies.size'");
  expect_error(with_value(good, "landmark_sizes", "[\"nan\""), "key 'landmark_sizes'");
  expect_error(with_value(good, "landmark_sizes", "[-0.1"), "key 'landmark_sizes'");
  expect_error(with_value(good, "dt", "0"), "key 'dt'");
  expect_error(with_value(good, "damping", "\"nan\""), "key 'physics.damping'");
  expect_error(with_value(good, "contact_force", "-5"), "key 'physics.contact_force'");
  expect_error(with_value(good, "contact_margin", "0"), "key 'physics.contact_margin'");
  expect_error(with_value(good, "default_sensitivity", "\"inf\""), "key 'physics.default_sensitivity'");
  expect_error(with_value(good, "num_agents", "4294967298"), "key 'num_agents'");
  expect_error(with_value(good, "horizon", "4294967299"), "key 'horizon'");
}

TEST(VizRollout, StepNumbersThatWouldWrapAreRefusedNamingKeyAndLine) {
  const std::string good = viz::to_jsonl(record(small_config({"agents=2", "horizon=3"}), 1));
  const auto step = good.find("\"kind\":\"step\"");
  const std::string head = good.substr(0, step), tail = good.substr(step);
  expect_error(head + with_value(tail, "action", "[4294967296"), "bad.jsonl:3: key 'action'");
  expect_error(head + with_value(tail, "action", "[18446744073709551615"), "bad.jsonl:3: key 'action'");
  expect_error(head + with_value(tail, "agent_done", "[4294967297"), "bad.jsonl:3: key 'agent_done'");
  expect_error(head + with_value(tail, "t", "4294967296"), "bad.jsonl:3: key 't'");
  expect_error(head + with_value(tail, "pos", "[[\"nan\""), "bad.jsonl:3: key 'pos'");
  expect_error(head + with_value(tail, "reward", "[1e999"), "bad.jsonl:3: not valid JSON");
}

}  // namespace

namespace {

// The task's view says whose goal each landmark is; the header carries it, and
// files written before the field read as before (landmark l is learner l's).
TEST(VizRollout, LandmarksSayWhoseGoalTheyAre) {
  const viz::Rollout r = record(small_config({"agents=3", "horizon=2"}), 1);
  EXPECT_EQ(r.header.landmark_owner, (std::vector<int>{0, 1, 2}));
  const std::string text = viz::to_jsonl(r);
  const std::string field = ",\"landmark_owner\":[0,1,2]";
  const auto at = text.find(field);
  ASSERT_NE(at, std::string::npos);
  EXPECT_EQ(viz::parse_jsonl(text, "t.jsonl").header.landmark_owner, (std::vector<int>{0, 1, 2}));
  std::string old = text;
  old.erase(at, field.size());
  EXPECT_EQ(viz::parse_jsonl(old, "old.jsonl").header.landmark_owner, (std::vector<int>{0, 1, 2}));
  expect_error(with_value(text, "landmark_owner", "[3"), "key 'landmark_owner' must hold learner indices");
  expect_error(with_value(text, "landmark_owner", "[0.5"), "key 'landmark_owner'");
  expect_error(with_value(text, "landmark_owner", "[-2"), "key 'landmark_owner'");
  std::string short_list = text;
  short_list.replace(at, field.size(), ",\"landmark_owner\":[0,1]");
  expect_error(short_list, "key 'landmark_owner' has 2 entries, expected 3");
  // A task without landmarks writes no such field: its files are what they were.
  const viz::Rollout pp = record(small_config({"env.name=predator_prey", "predators=2", "prey=1", "horizon=2"}), 1);
  EXPECT_TRUE(pp.header.landmark_owner.empty());
  EXPECT_EQ(viz::to_jsonl(pp).find("landmark_owner"), std::string::npos);
}

// multi_goal's hazards: the header says which landmarks are hazard regions;
// tasks without hazards write no such field.
TEST(VizRollout, HazardLandmarksAreMarked) {
  const viz::Rollout r = record(small_config({"env.name=multi_goal", "agents=2", "hazards=2", "horizon=3"}), 1);
  EXPECT_EQ(r.header.landmark_owner, (std::vector<int>{0, 1, -1, -1}));
  EXPECT_EQ(r.header.landmark_hazard, (std::vector<std::uint8_t>{0, 0, 1, 1}));
  EXPECT_EQ(r.header.landmark_sizes[2], 0.2);
  const std::string text = viz::to_jsonl(r);
  EXPECT_EQ(viz::parse_jsonl(text, "t.jsonl").header.landmark_hazard, r.header.landmark_hazard);
  expect_error(with_value(text, "landmark_hazard", "[2"), "key 'landmark_hazard' must hold 0 or 1");
  const viz::Rollout cn = record(small_config({"agents=3", "horizon=2"}), 1);
  EXPECT_TRUE(cn.header.landmark_hazard.empty());
  EXPECT_EQ(viz::to_jsonl(cn).find("landmark_hazard"), std::string::npos);
}

}  // namespace
