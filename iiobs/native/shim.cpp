// A C ABI over Pinocchio for iiobs's compiled loops (numba calls these by symbol name).
// One handle = one model and its own data; every array is a contiguous float64 buffer, and
// configurations are Pinocchio's (nq), velocities and torques nv. Matrices are column-major.
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <vector>
#include <exception>
#include <string>

namespace {
struct Handle {
  pinocchio::Model model;
  pinocchio::Data data;
  pinocchio::Data::Matrix6x jacobian;
  explicit Handle(const pinocchio::Model& m)
      : model(m), data(m), jacobian(pinocchio::Data::Matrix6x::Zero(6, m.nv)) {}
};
using Vec = Eigen::Map<const Eigen::VectorXd>;
using Out = Eigen::Map<Eigen::VectorXd>;
inline Handle& H(std::int64_t h) { return *reinterpret_cast<Handle*>(h); }
}  // namespace

extern "C" {

// The model from Pinocchio's text serialisation (Model.saveToString()); 0 on failure.
std::int64_t iiobs_create(const char* text, std::int64_t size) {
  try {
    pinocchio::Model model;
    model.loadFromString(std::string(text, static_cast<std::size_t>(size)));
    return reinterpret_cast<std::int64_t>(new Handle(model));
  } catch (const std::exception&) {
    return 0;
  }
}

void iiobs_destroy(std::int64_t h) { delete reinterpret_cast<Handle*>(h); }

std::int64_t iiobs_nv(std::int64_t h) { return H(h).model.nv; }

// a = M^-1 (tau - C v - g): forward dynamics (ABA)
void iiobs_aba(std::int64_t h, const double* q, const double* v, const double* tau, double* a) {
  Handle& x = H(h);
  const int nq = x.model.nq, nv = x.model.nv;
  Out(a, nv) = pinocchio::aba(x.model, x.data, Vec(q, nq), Vec(v, nv), Vec(tau, nv));
}

// tau = M a + C v + g: inverse dynamics (RNEA)
void iiobs_rnea(std::int64_t h, const double* q, const double* v, const double* a, double* tau) {
  Handle& x = H(h);
  const int nq = x.model.nq, nv = x.model.nv;
  Out(tau, nv) = pinocchio::rnea(x.model, x.data, Vec(q, nq), Vec(v, nv), Vec(a, nv));
}

void iiobs_gravity(std::int64_t h, const double* q, double* g) {
  Handle& x = H(h);
  Out(g, x.model.nv) = pinocchio::computeGeneralizedGravity(x.model, x.data, Vec(q, x.model.nq));
}

// M(q), both triangles (nv x nv)
void iiobs_crba(std::int64_t h, const double* q, double* m) {
  Handle& x = H(h);
  const int nv = x.model.nv;
  pinocchio::crba(x.model, x.data, Vec(q, x.model.nq));
  x.data.M.triangularView<Eigen::StrictlyLower>() =
      x.data.M.transpose().triangularView<Eigen::StrictlyLower>();
  Eigen::Map<Eigen::MatrixXd>(m, nv, nv) = x.data.M;
}

// Linear rows (3 x nv) of the frame's Jacobian, world-aligned at the frame, and its position.
void iiobs_frame_jacobian(std::int64_t h, const double* q, std::int64_t frame, double* jac,
                          double* position) {
  Handle& x = H(h);
  const int nv = x.model.nv;
  x.jacobian.setZero();
  pinocchio::computeFrameJacobian(x.model, x.data, Vec(q, x.model.nq),
                                  static_cast<pinocchio::FrameIndex>(frame),
                                  pinocchio::LOCAL_WORLD_ALIGNED, x.jacobian);
  Eigen::Map<Eigen::MatrixXd>(jac, 3, nv) = x.jacobian.topRows<3>();
  Out(position, 3) = x.data.oMf[static_cast<std::size_t>(frame)].translation();
}

void iiobs_frame_position(std::int64_t h, const double* q, std::int64_t frame,
                          double* position) {
  Handle& x = H(h);
  pinocchio::forwardKinematics(x.model, x.data, Vec(q, x.model.nq));
  Out(position, 3) =
      pinocchio::updateFramePlacement(x.model, x.data, static_cast<pinocchio::FrameIndex>(frame))
          .translation();
}

// The C++ floor: median over 7 repetitions of the time (us) of one call of each algorithm
// above, called `calls` times in a row at (q, v, tau), into out[0..5]: aba, rnea, gravity,
// crba, frame_jacobian, frame_position. v changes by 1e-12 per call so nothing is hoisted.
void iiobs_floor(std::int64_t h, const double* q, const double* v0, const double* tau,
                 std::int64_t frame, std::int64_t calls, double* out) {
  Handle& x = H(h);
  const int nv = x.model.nv;
  Eigen::VectorXd v = Vec(v0, nv), result(nv);
  Eigen::MatrixXd m(nv, nv), jac(nv, 3);
  Eigen::Vector3d position;
  for (int algo = 0; algo < 6; ++algo) {
    std::vector<double> times;
    for (int rep = 0; rep < 7; ++rep) {
      auto t0 = std::chrono::steady_clock::now();
      for (std::int64_t i = 0; i < calls; ++i) {
        switch (algo) {
          case 0: iiobs_aba(h, q, v.data(), tau, result.data()); break;
          case 1: iiobs_rnea(h, q, v.data(), tau, result.data()); break;
          case 2: iiobs_gravity(h, q, result.data()); break;
          case 3: iiobs_crba(h, q, m.data()); break;
          case 4: iiobs_frame_jacobian(h, q, frame, jac.data(), position.data()); break;
          default: iiobs_frame_position(h, q, frame, position.data()); break;
        }
        v[0] += 1e-12;
      }
      auto t1 = std::chrono::steady_clock::now();
      times.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count() / calls);
    }
    std::sort(times.begin(), times.end());
    out[algo] = times[3];
  }
}

}  // extern "C"
