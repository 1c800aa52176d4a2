// Per-call timings of Pinocchio (C++, from the PyPI wheel `pin`) on the UR5 of
// model/robots/ur5.urdf, for the side-by-side figures in docs/benchmarks.md; built and run by
// run.sh beside this file. Each algorithm: 200 batches of 2000 calls; prints the minimum and
// the median of the per-call time over the batches, ns.
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/parsers/urdf.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

namespace pin = pinocchio;

template <class F>
static void time(const char* name, F&& f) {
  std::vector<double> per_call;
  const int batches = 200, calls = 2000;
  for (int b = 0; b < batches; ++b) {
    auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < calls; ++k) f();
    auto t1 = std::chrono::steady_clock::now();
    per_call.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / calls);
  }
  std::sort(per_call.begin(), per_call.end());
  std::printf("%-18s min %7.1f ns   median %7.1f ns\n", name, per_call.front(),
              per_call[per_call.size() / 2]);
}

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s UR5.urdf\n", argv[0]);
    return 2;
  }
  pin::Model model;
  pin::urdf::buildModel(argv[1], model);
  pin::Data data(model);
  // A fixed state (the same for every run), not a random one.
  Eigen::VectorXd q(model.nq), v(model.nv), a(model.nv), tau(model.nv);
  for (int i = 0; i < model.nv; ++i) {
    q[i] = 0.3 - 0.2 * i;
    v[i] = 0.5 - 0.15 * i;
    a[i] = 1.5 - 0.4 * i;
    tau[i] = 10.0 - 3.0 * i;
  }
  std::printf("pinocchio %s, %s: nq = %d\n", PINOCCHIO_VERSION, model.name.c_str(), model.nq);
  time("fk", [&] { pin::forwardKinematics(model, data, q); });
  time("rnea", [&] { pin::rnea(model, data, q, v, a); });
  time("mass_matrix", [&] { pin::crba(model, data, q); });
  time("gravity", [&] { pin::computeGeneralizedGravity(model, data, q); });
  time("forward_dynamics", [&] { pin::aba(model, data, q, v, tau); });
  return 0;
}
