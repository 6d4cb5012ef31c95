// Pinocchio side of the robomach kinematics benchmark (see run.sh).
//
// Usage: fk_jacobian <gp225.urdf> [robomach_poses.txt]
//
// Loads the GP225 URDF with pinocchio::urdf::buildModel, adds a "tcp" frame 0.3 m along tool0 z
// (robomach's bench TCP), generates the same 1024 random in-limit poses as
// native/benches/kinematics.rs (same LCG, same seed, same arithmetic) and times, per call:
//   fk                    forwardKinematics + updateFramePlacement(tool0)
//   fk_jacobian           computeFrameJacobian(tcp, LOCAL_WORLD_ALIGNED) alone: it runs the
//                         forward pass over the supporting joints itself and leaves the tcp
//                         placement in data.oMf, so it returns what robomach's tool_jacobian does
//                         (the fair row; calling forwardKinematics first would run FK twice)
//   joint_jacobians       computeJointJacobians + updateFramePlacement(tcp) + getFrameJacobian
// If the robomach file is given (written by the Rust bench with ROBOMACH_POSES_OUT), checks that
// the poses are bit-identical and that tool0 position/rotation and the tcp Jacobian agree.
// Output: human-readable lines plus "RESULT <name> <ns>" lines for run.sh.

#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/parsers/urdf.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace {

constexpr std::size_t kPoses = 1024;  // power of two, index wraps with a mask
constexpr std::uint64_t kSeed = 12345;

// Robot::gp225() limits [deg] (S L U R B T), converted exactly like Rust's f64::to_radians.
constexpr double kLimitsDeg[6][2] = {{-180.0, 180.0}, {-60.0, 76.0}, {-86.0, 90.0},
                                     {-360.0, 360.0}, {-125.0, 125.0}, {-360.0, 360.0}};

std::vector<Eigen::VectorXd> random_poses() {
  const double rad_per_deg = M_PI / 180.0;
  std::uint64_t seed = kSeed;
  std::vector<Eigen::VectorXd> poses;
  poses.reserve(kPoses);
  for (std::size_t n = 0; n < kPoses; ++n) {
    Eigen::VectorXd q(6);
    for (int i = 0; i < 6; ++i) {
      seed = seed * 6364136223846793005ULL + 1442695040888963407ULL;
      const double u = static_cast<double>(seed >> 11) / static_cast<double>(1ULL << 53);
      const double lo = kLimitsDeg[i][0] * rad_per_deg;
      const double hi = kLimitsDeg[i][1] * rad_per_deg;
      q[i] = lo + (hi - lo) * u;
    }
    poses.push_back(q);
  }
  return poses;
}

// Make a value opaque to the optimizer / force results to memory (like Rust's black_box).
template <typename T>
inline void opaque(T& v) {
  asm volatile("" : "+r"(v));
}
inline void clobber() { asm volatile("" : : : "memory"); }

// Median over rounds of the per-call time [ns]; each round runs ~0.25 s.
template <typename F>
double time_per_call(F&& call) {
  using clock = std::chrono::steady_clock;
  std::size_t n = 1000;
  for (;;) {  // calibrate
    const auto t0 = clock::now();
    for (std::size_t i = 0; i < n; ++i) call();
    const double s = std::chrono::duration<double>(clock::now() - t0).count();
    if (s > 0.05) {
      n = static_cast<std::size_t>(static_cast<double>(n) * 0.25 / s) + 1;
      break;
    }
    n *= 4;
  }
  std::vector<double> rounds;
  for (int r = 0; r < 11; ++r) {
    const auto t0 = clock::now();
    for (std::size_t i = 0; i < n; ++i) call();
    const double s = std::chrono::duration<double>(clock::now() - t0).count();
    rounds.push_back(s * 1e9 / static_cast<double>(n));
  }
  std::sort(rounds.begin(), rounds.end());
  return rounds[rounds.size() / 2];
}

// robomach reference: q(6) flange_p(3) flange_R(9, row-major) tcp_J(36, row-major) per line.
struct Reference {
  Eigen::VectorXd q;
  Eigen::Vector3d p;
  Eigen::Matrix3d r;
  Eigen::Matrix<double, 6, 6> j;
};

std::vector<Reference> read_reference(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path);
  std::vector<Reference> out;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream s(line);
    std::vector<double> v;
    double x;
    while (s >> x) v.push_back(x);
    if (v.size() != 6 + 3 + 9 + 36) throw std::runtime_error("bad line in " + path);
    Reference ref;
    ref.q = Eigen::Map<Eigen::VectorXd>(v.data(), 6);
    ref.p = Eigen::Map<Eigen::Vector3d>(v.data() + 6);
    ref.r = Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(v.data() + 9);
    ref.j = Eigen::Map<Eigen::Matrix<double, 6, 6, Eigen::RowMajor>>(v.data() + 18);
    out.push_back(ref);
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s <gp225.urdf> [robomach_poses.txt]\n", argv[0]);
    return 2;
  }
  pinocchio::Model model;
  pinocchio::urdf::buildModel(argv[1], model);
  const auto tool0 = model.getFrameId("tool0");
  const auto& f0 = model.frames[tool0];
  const pinocchio::SE3 tcp_offset(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.0, 0.0, 0.3));
  const auto tcp = model.addFrame(
      pinocchio::Frame("tcp", f0.parentJoint, tool0, f0.placement * tcp_offset, pinocchio::OP_FRAME));
  pinocchio::Data data(model);
  std::printf("model %s: nq %d, nv %d, frames %zu; joints:", model.name.c_str(), model.nq, model.nv,
              model.frames.size());
  for (std::size_t i = 1; i < model.joints.size(); ++i) std::printf(" %s", model.joints[i].shortname().c_str());
  std::printf("\n");
  if (model.nq != 6 || model.nv != 6) {
    std::fprintf(stderr, "expected a 6-dof model\n");
    return 2;
  }

  const std::vector<Eigen::VectorXd> poses = random_poses();
  pinocchio::Data::Matrix6x jac(6, model.nv);
  jac.setZero();

  int status = 0;
  if (argc >= 3) {
    const std::vector<Reference> ref = read_reference(argv[2]);
    if (ref.size() != poses.size()) {
      std::fprintf(stderr, "reference has %zu poses, expected %zu\n", ref.size(), poses.size());
      return 2;
    }
    double dq = 0.0, dp = 0.0, dr = 0.0, dj = 0.0;
    for (std::size_t k = 0; k < poses.size(); ++k) {
      dq = std::max(dq, (poses[k] - ref[k].q).cwiseAbs().maxCoeff());
      pinocchio::forwardKinematics(model, data, poses[k]);
      const pinocchio::SE3& t0 = pinocchio::updateFramePlacement(model, data, tool0);
      dp = std::max(dp, (t0.translation() - ref[k].p).cwiseAbs().maxCoeff());
      dr = std::max(dr, (t0.rotation() - ref[k].r).cwiseAbs().maxCoeff());
      jac.setZero();
      pinocchio::computeFrameJacobian(model, data, poses[k], tcp, pinocchio::LOCAL_WORLD_ALIGNED, jac);
      dj = std::max(dj, (jac - ref[k].j).cwiseAbs().maxCoeff());
    }
    const bool ok = dq == 0.0 && dp <= 1e-12 && dr <= 1e-12 && dj <= 1e-12;
    std::printf(
        "check vs robomach over %zu poses: max |dq| %.3g (identical poses: %s), tool0 max |dp| %.3g m, "
        "max |dR| %.3g, tcp Jacobian max |dJ| %.3g -> %s (tolerance 1e-12)\n",
        poses.size(), dq, dq == 0.0 ? "yes" : "NO", dp, dr, dj, ok ? "OK" : "MISMATCH");
    std::printf("CHECK dq %.3e dp %.3e dR %.3e dJ %.3e %s\n", dq, dp, dr, dj, ok ? "OK" : "MISMATCH");
    if (!ok) status = 1;
  }

  const std::size_t mask = kPoses - 1;
  std::size_t k = 0;
  const double fk = time_per_call([&] {
    k = (k + 1) & mask;
    opaque(k);
    pinocchio::forwardKinematics(model, data, poses[k]);
    pinocchio::updateFramePlacement(model, data, tool0);
    clobber();
  });
  const double fk_jac = time_per_call([&] {
    k = (k + 1) & mask;
    opaque(k);
    pinocchio::computeFrameJacobian(model, data, poses[k], tcp, pinocchio::LOCAL_WORLD_ALIGNED, jac);
    clobber();
  });
  const double joint_jacs = time_per_call([&] {
    k = (k + 1) & mask;
    opaque(k);
    pinocchio::computeJointJacobians(model, data, poses[k]);
    pinocchio::updateFramePlacement(model, data, tcp);
    pinocchio::getFrameJacobian(model, data, tcp, pinocchio::LOCAL_WORLD_ALIGNED, jac);
    clobber();
  });
  std::printf("fk (forwardKinematics + updateFramePlacement)                 %8.1f ns\n", fk);
  std::printf("fk_jacobian (computeFrameJacobian LWA, includes FK)           %8.1f ns\n", fk_jac);
  std::printf("joint_jacobians (computeJointJacobians + getFrameJacobian)    %8.1f ns\n", joint_jacs);
  std::printf("RESULT fk %.2f\nRESULT fk_jacobian %.2f\nRESULT joint_jacobians %.2f\n", fk, fk_jac, joint_jacs);
  return status;
}
