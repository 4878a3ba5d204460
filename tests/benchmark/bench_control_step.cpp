// One control step of the bilateral controller (velocity estimation, transparency layer, friction
// reclaim, passivity layer) for N = 1 and N = 7 joints, per estimator.
//   build/tests/benchmark/bench_control_step --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>

#include "teleop/control/bilateral_controller.hpp"

namespace {

using namespace teleop::control;

void control_step(benchmark::State& state) {
  const int joints = static_cast<int>(state.range(0));
  auto p = ControllerParameters::paper_table1();
  p.joints = joints;
  p.gains = TransparencyGains::uniform(joints, 100.0, 10.0);
  for (int i = 1; i < joints; ++i) p.slave_friction[static_cast<std::size_t>(i)] = p.slave_friction[0];
  p.estimator.kind = static_cast<EstimatorKind>(state.range(1));
  auto controller = std::make_unique<BilateralController>(p);
  Measurements m;
  m.master_position = JointVector::Zero(joints);
  m.slave_position = JointVector::Zero(joints);
  m.interaction_force = JointVector::Zero(joints);
  long k = 0;
  for (auto _ : state) {
    const double t = static_cast<double>(k++) * 1e-3;
    m.master_position.setConstant(0.25 * std::sin(t));
    m.slave_position.setConstant(0.2 * std::sin(t - 0.1));
    benchmark::DoNotOptimize(controller->step(m));
    benchmark::DoNotOptimize(controller->output().slave_torque.data());
  }
  state.SetLabel(std::string(to_string(p.estimator.kind)));
}

}  // namespace

BENCHMARK(control_step)
    ->ArgNames({"joints", "estimator"})
    ->ArgsProduct({{1, 7},
                   {static_cast<int>(EstimatorKind::none), static_cast<int>(EstimatorKind::paper),
                    static_cast<int>(EstimatorKind::windowed), static_cast<int>(EstimatorKind::multiwindow)}});

BENCHMARK_MAIN();
