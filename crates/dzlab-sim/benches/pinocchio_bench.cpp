// Pinocchio in C++ on the arms and the closed loop of crates/dzlab-sim/benches/chain.rs.
// Built and run by crates/dzlab-sim/benches/pinocchio_bench.sh (headers and libraries of `pip install pin`).
// The wheel ships no urdfdom headers, so the script has Python load the URDFs and save the models as
// Pinocchio text archives, which this program loads.
#include <pinocchio/multibody.hpp>

#include <pinocchio/serialization.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <chrono>
#include <cstdio>
#include <random>
#include <vector>

using namespace pinocchio;
using Clock = std::chrono::steady_clock;

template <class F> double per_call_ns(F f, int calls) {
  double best = 1e300;
  for (int r = 0; r < 7; ++r) {
    auto t0 = Clock::now();
    for (int k = 0; k < calls; ++k) f(k);
    double dt = std::chrono::duration<double, std::nano>(Clock::now() - t0).count() / calls;
    if (dt < best) best = dt;
  }
  return best;
}

void algorithms(const std::string &urdf, const char *label) {
  Model model;
  model.loadFromText(urdf);
  Data data(model);
  std::mt19937_64 g(1);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Eigen::VectorXd> q(64), v(64), a(64);
  for (int k = 0; k < 64; ++k) {
    q[k] = Eigen::VectorXd(model.nq); v[k] = Eigen::VectorXd(model.nv); a[k] = Eigen::VectorXd(model.nv);
    for (int i = 0; i < model.nv; ++i) { q[k][i] = 3 * u(g); v[k][i] = 2 * u(g); a[k][i] = 50 * u(g); }
  }
  double sink = 0;
  double r = per_call_ns([&](int k) { rnea(model, data, q[k & 63], v[k & 63], a[k & 63]); sink += data.tau[0]; }, 200000);
  double b = per_call_ns([&](int k) { aba(model, data, q[k & 63], v[k & 63], a[k & 63]); sink += data.ddq[0]; }, 200000);
  double c = per_call_ns([&](int k) { crba(model, data, q[k & 63]); sink += data.M(0, 0); }, 200000);
  std::printf("%s: rnea %.3f us   aba %.3f us   crba %.3f us   (C++, best of 7)  [%g]\n", label, r / 1e3, b / 1e3, c / 1e3, sink * 0);
}

void pd_loop(const std::string &urdf) {
  Model model;
  model.loadFromText(urdf);
  const double arm[7] = {0.1, 0.1, 0.05, 0.05, 0.02, 0.02, 0.01};
  for (int i = 0; i < 7; ++i) model.armature[i] = arm[i];
  Data data(model);
  const double kp[7] = {300, 300, 150, 150, 50, 30, 10}, kd[7] = {30, 30, 15, 15, 5, 3, 1};
  const double h = 1e-3;
  const int n = 20000;
  double best = 1e300;
  Eigen::VectorXd qf;
  for (int rep = 0; rep < 5; ++rep) {
    auto t0 = Clock::now();
    Eigen::VectorXd q = Eigen::VectorXd::Zero(7), v = Eigen::VectorXd::Zero(7), uu(7), qr(7), vr(7);
    std::vector<double> trace;
    trace.reserve((n + 1) * 36);
    for (int k = 0; k <= n; ++k) {
      double t = k * h;
      for (int j = 0; j < 7; ++j) { double w = 1.0 + 0.1 * j; qr[j] = 0.2 + 0.5 * std::sin(w * t); vr[j] = 0.5 * w * std::cos(w * t); }
      computeGeneralizedGravity(model, data, q);
      for (int j = 0; j < 7; ++j) uu[j] = kp[j] * (qr[j] - q[j]) + kd[j] * (vr[j] - v[j]) + data.g[j];
      trace.push_back(t);
      for (int j = 0; j < 7; ++j) { trace.push_back(q[j]); trace.push_back(v[j]); trace.push_back(qr[j]); trace.push_back(uu[j]); trace.push_back(uu[j]); }
      if (k == n) break;
      Eigen::VectorXd k1v = aba(model, data, q, v, uu), k1q = v;
      Eigen::VectorXd k2q = v + 0.5 * h * k1v, k2v = aba(model, data, q + 0.5 * h * k1q, k2q, uu);
      Eigen::VectorXd k3q = v + 0.5 * h * k2v, k3v = aba(model, data, q + 0.5 * h * k2q, k3q, uu);
      Eigen::VectorXd k4q = v + h * k3v, k4v = aba(model, data, q + h * k3q, k4q, uu);
      q += h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q);
      v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
    }
    double dt = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    if (dt < best) best = dt;
    qf = q;
  }
  std::printf("7-DOF PD loop, 20 s at 1 kHz (RK4, 4 ABA + 1 gravity per tick, trace recorded): %.1f ms (C++, best of 5)\n", best);
  std::printf("  final q = [%f %f %f %f %f %f %f]\n", qf[0], qf[1], qf[2], qf[3], qf[4], qf[5], qf[6]);
}

int main(int argc, char **argv) {
  std::string root = argc > 1 ? argv[1] : "."; // folder of the model archives
  algorithms(root + "/mh24_class.txt", "6-DOF mh24_class");
  algorithms(root + "/iiwa14_class.txt", "7-DOF iiwa14_class");
  pd_loop(root + "/iiwa14_class.txt");
}
