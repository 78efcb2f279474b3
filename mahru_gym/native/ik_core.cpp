// The compiled IK + feed-forward of one control tick and the env's estimator (mahru_gym.native,
// opt-in: SimConfig native_ik / the env's `native_ik`): ports of
// mahru_gym.control.ik.WholeBodyIK.solve, mahru_gym.control.feedforward.Feedforward.torques and
// the forward kinematics of mahru_gym.envs.observations.Estimator on Pinocchio's C++ API, through
// pybind11.
// The Pinocchio model is the package's own (`load_pinocchio()`, serialised with
// `Model.saveToString`), so both paths solve on one model built from the one MJCF. The same steps
// in the same order as the Python code; the LU is Eigen's partial-pivot one instead of LAPACK's
// dgetrf (the same algorithm, other rounding: the two agree to about 1e-13, tests/test_native.py).
#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/model.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>
#include <pinocchio/spatial.hpp>

#include <Eigen/LU>
#include <mujoco/mujoco.h>
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>

#include <algorithm>
#include <csetjmp>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace py = pybind11;
using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using RowMat3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;
constexpr int N_TASK = 18;
const auto LWA = pinocchio::LOCAL_WORLD_ALIGNED;
template <typename T>
using CRef = Eigen::Ref<const T>;

namespace {
// `walking.footsteps.wrap_angle`: Python's floored float modulo, then minus pi
double wrap_angle(double a) {
  const double m = 2 * M_PI;
  double r = std::fmod(a + M_PI, m);
  if (r != 0.0) {
    if (r < 0.0) r += m;
  } else {
    r = 0.0;
  }
  return r - M_PI;
}

// MuJoCo's errors inside SimCore's calls: MuJoCo's default handler prints and exits the process;
// this one jumps back to the call, which raises them in Python as mujoco.FatalError, the Python
// bindings' own way (python/mujoco/errors.h): setjmp before entering MuJoCo, longjmp from the
// log handler, no C++ exception thrown through C frames. The handler is the calling thread's
// (MuJoCo's per-thread one, as the bindings set it; MuJoCo's global one for the call where a
// MuJoCo lacks it: then a process must step MuJoCo from one thread). Other messages (warnings)
// go to the handler that was active before, called directly (MuJoCo's dispatch ignores a
// message sent from inside a handler).
extern "C" mjfLogHandler _mjPRIVATE_setTlsLogHandler(mjfLogHandler) __attribute__((weak));
extern "C" mjfLogHandler _mjPRIVATE_getGlobalLogHandler(void) __attribute__((weak));
thread_local std::jmp_buf mj_jump;
thread_local char mj_error[1200];
thread_local mjfLogHandler mj_forward = nullptr;

void on_mujoco_message(const mjLogMessage* msg) {
  if (msg->level != mjLOG_ERROR) {
    if (mj_forward != nullptr) mj_forward(msg);
    return;
  }
  std::snprintf(mj_error, sizeof mj_error, "%s%s%s", msg->func ? msg->func : "",
                msg->func ? ": " : "", msg->subject);
  std::longjmp(mj_jump, 1);
}

// install the handler; -> the one to put back (`restore_handler`)
mjfLogHandler install_handler() {
  if (_mjPRIVATE_setTlsLogHandler != nullptr) {
    mjfLogHandler prev = _mjPRIVATE_setTlsLogHandler(&on_mujoco_message);
    mj_forward = prev != nullptr ? prev
                 : _mjPRIVATE_getGlobalLogHandler != nullptr ? _mjPRIVATE_getGlobalLogHandler()
                                                             : nullptr;
    return prev;
  }
  mjfLogHandler prev = mju_setLogHandler(&on_mujoco_message);  // never NULL: the default's
  mj_forward = prev;
  return prev;
}

void restore_handler(mjfLogHandler prev) {
  if (_mjPRIVATE_setTlsLogHandler != nullptr) {
    _mjPRIVATE_setTlsLogHandler(prev);
  } else {
    mju_setLogHandler(prev);
  }
  mj_forward = nullptr;
}

// `n_off` mj_step calls with the sensor stage off, then `n_on` with it on (the model's disable
// flags restored after), then mj_subtreeVel if `subtree`; false after a MuJoCo error (its
// message in mj_error). No object with a destructor lives in this frame (setjmp / longjmp).
bool guarded_mujoco(mjModel* m, mjData* d, int n_off, int n_on, bool subtree) {
  const int flags = m->opt.disableflags;
  const mjfLogHandler prev = install_handler();
  if (setjmp(mj_jump) == 0) {
    if (n_off > 0) {
      m->opt.disableflags = flags | mjDSBL_SENSOR;
      for (int i = 0; i < n_off; ++i) mj_step(m, d);
      m->opt.disableflags = flags;
    }
    for (int i = 0; i < n_on; ++i) mj_step(m, d);
    if (subtree) mj_subtreeVel(m, d);
    restore_handler(prev);
    return true;
  }
  m->opt.disableflags = flags;
  restore_handler(prev);
  return false;
}

// a MuJoCo error, raised in Python as mujoco.FatalError (the module's exception translator)
struct MujocoFatalError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// after a failed `guarded_mujoco` (with the GIL held): a Python callback's exception (a MuJoCo
// callback set from Python that raised: the bindings' trampoline ends in mju_error), else
// MuJoCo's error
[[noreturn]] void raise_mujoco_error() {
  if (PyErr_Occurred()) throw py::error_already_set();
  throw MujocoFatalError(mj_error);
}

// sim.measure.zmp_of_feet, one foot at a time: `add` takes a foot's sensor-site rotation `r`
// (9, row-major, site to world axes), its F/T force `f` and torque `t` (3 each, site frame), the
// site position `p` (3), the foot's CoM `c` (x, y), its weight `w` along z (mass x gravity_z)
// and the sole's height, and returns the foot's vertical ground reaction; `zmp` the ZMP (false
// if no foot carries FZ_MIN_N). The same expressions in the same order as the Python.
struct ZmpOfFeet {
  static constexpr double FZ_MIN_N = 15.0;  // sim.measure.FZ_MIN_N
  double num_x = 0.0, num_y = 0.0, den = 0.0;

  double add(const double* r, const double* f, const double* t, const double* p, const double* c,
             double w, double sole_z) {
    const double gx = -(r[0] * f[0] + r[1] * f[1] + r[2] * f[2]);
    const double gy = -(r[3] * f[0] + r[4] * f[1] + r[5] * f[2]);
    const double gzf = -(r[6] * f[0] + r[7] * f[1] + r[8] * f[2] + w);
    const double tx = -(r[0] * t[0] + r[1] * t[1] + r[2] * t[2]) - (c[1] - p[1]) * w;
    const double ty = -(r[3] * t[0] + r[4] * t[1] + r[5] * t[2]) + (c[0] - p[0]) * w;
    if (gzf < FZ_MIN_N) return gzf;
    const double h = p[2] - sole_z;
    num_x += (p[0] - (ty + h * gx) / gzf) * gzf;
    num_y += (p[1] + (tx - h * gy) / gzf) * gzf;
    den += gzf;
    return gzf;
  }

  bool zmp(double* out) const {
    if (!(den > 0)) return false;
    out[0] = num_x / den;
    out[1] = num_y / den;
    return true;
  }
};

// feedforward.left_load_fraction: the left foot's share of the load for `support` (0 double,
// 1 left, 2 right), the soles' centres and the reference ZMP
double left_load_fraction(int support, const double* left, const double* right,
                          const double* zmp) {
  if (support == 1) return 1.0;
  if (support == 2) return 0.0;
  const double dx = left[0] - right[0], dy = left[1] - right[1];
  const double d2 = dx * dx + dy * dy;
  if (d2 < 1e-12) return 0.5;
  const double frac = ((zmp[0] - right[0]) * dx + (zmp[1] - right[1]) * dy) / d2;
  return std::min(std::max(frac, 0.0), 1.0);
}
}  // namespace

class IkCore {
 public:
  IkCore(const std::string& model_str, const Vec& q_init, int fid_l, int fid_r, int fid_p,
         int leg_q0, const Vec& q_lo, const Vec& q_hi, int iterations, double damping,
         double singular_ratio, bool feedforward, double eps_load)
      : fid_l_(fid_l), fid_r_(fid_r), fid_p_(fid_p), leg_q0_(leg_q0), q_lo_(q_lo), q_hi_(q_hi),
        iterations_(iterations), damping_(damping), singular_ratio_(singular_ratio),
        feedforward_(feedforward), eps_load_(eps_load) {
    if (iterations < 1) throw std::invalid_argument("iterations must be >= 1");
    model_.loadFromString(model_str);
    // the sizes checked here: with -DNDEBUG neither Eigen nor Pinocchio asserts them later
    if (model_.nq < 7 || model_.nv < N_TASK)
      throw std::invalid_argument("the model needs a free flyer and the 12 leg joints");
    if (q_init.size() != model_.nq) throw std::invalid_argument("q_init has the wrong size");
    if (q_lo.size() != q_hi.size() || q_lo.size() != N_TASK - 6)
      throw std::invalid_argument("q_lo and q_hi must have one entry per leg joint (12)");
    if (leg_q0 < 7 || leg_q0 + q_lo.size() > model_.nq)
      throw std::invalid_argument("the leg joints' q block is outside the model's q");
    for (int f : {fid_l, fid_r, fid_p})
      if (f < 0 || f >= static_cast<int>(model_.nframes))
        throw std::invalid_argument("a frame id is outside the model's frames");
    data_ = pinocchio::Data(model_);
    data_ff_ = pinocchio::Data(model_);
    q_ = q_init;
    jac_ = Mat::Zero(N_TASK, model_.nv);
    frame_jac_ = Mat::Zero(6, model_.nv);
    zero_nv_ = Vec::Zero(model_.nv);
    q_next_ = Vec::Zero(model_.nq);
  }

  // a new start (a new controller on the same model): the IK state only
  void reset(const Vec& q) {
    if (q.size() != model_.nq) throw std::invalid_argument("q has the wrong size");
    q_ = q;
    kin_valid_ = false;
  }

  // one tick: targets -> (q, v, a, residual, limited, tau_ff[nv - 6])
  // (the arguments as Eigen::Ref: NumPy's float64 C-order arrays are read in place, not copied)
  py::tuple solve(const CRef<Vec3>& p_com_in, const CRef<Vec3>& p_l_in, const CRef<RowMat3>& R_l_in,
                  const CRef<Vec3>& p_r_in, const CRef<RowMat3>& R_r_in,
                  const CRef<RowMat3>& R_p_in, const CRef<Vec>& xdot_in,
                  const CRef<Vec>& xddot_in, double alpha) {
    if (xdot_in.size() != N_TASK || xddot_in.size() != N_TASK)
      throw std::invalid_argument("xdot and xddot must have 18 entries");
    const Solution s = solve_targets(p_com_in, p_l_in, R_l_in, p_r_in, R_r_in, R_p_in, xdot_in,
                                     xddot_in, alpha);
    return py::make_tuple(s.q, s.v, s.a, s.residual, s.limited, s.tau);
  }

  // the servos' stiffness and damping (one per actuated joint, nv - 6) for `control`'s command
  void set_servos(const Vec& kp, const Vec& kv) {
    if (kp.size() != model_.nv - 6 || kv.size() != model_.nv - 6)
      throw std::invalid_argument("kp and kv must have one entry per actuated joint");
    kp_ = kp;
    kv_ = kv;
  }

  // One control tick in one call: the reference sample of one phase at time `t` and playback
  // rate `rate` (mahru_gym.walking.reference.WalkingReference._sample_in, then at_rate), its IK
  // targets (mahru_gym.control.walker.ik_targets, pelvis_rotation), the load split
  // (feedforward.left_load_fraction), the solve and the servo command (WalkingController
  // .compute), the same expressions in the same order.
  //   phase (44): t_start, duration, omega, support (0 double, 1 left, 2 right), swing side
  //     (0 none, 1 left, 2 right), the ZMP coefficients b4..b0 (5 x 2, row-major: x, y), the CoM
  //     coefficients k1, k2, q2, q1, q0 (5 x 2), the soles left_from, left_to, right_from,
  //     right_to (x, y, z, yaw each), the swing height, the swing's horizontal delay, the CoM
  //     height (`WalkingReference.native_phase`);
  //   offsets (13): the CoM offset (3), its velocity (3) and acceleration (3), world frame; the
  //     pelvis pitch and roll and their rates (4), used when `pelvis` is true.
  // -> (sample (37,): ReferenceSample's arrays in `_sample_in`'s order, at the rate; q, v, a,
  //     residual, limited, tau_ff, ctrl (nv - 6))
  py::tuple control(const CRef<Vec>& phase, double t, double rate, const CRef<Vec>& offsets,
                    bool pelvis) {
    if (phase.size() != 44) throw std::invalid_argument("phase must have 44 entries");
    if (offsets.size() != 13) throw std::invalid_argument("offsets must have 13 entries");
    if (kp_.size() != model_.nv - 6) throw std::invalid_argument("set_servos first");
    Eigen::Matrix<double, 37, 1> smp = sample(phase, t);
    if (rate != 1.0) {  // at_rate: velocities x rate, accelerations x rate^2
      const double r2 = rate * rate;
      for (int k : {3, 4, 5, 11, 12}) smp[k] = smp[k] * rate;
      for (int k = 6; k < 9; ++k) smp[k] = smp[k] * r2;
      for (int base : {13, 25}) {
        for (int k = 4; k < 8; ++k) smp[base + k] = smp[base + k] * rate;
        for (int k = 8; k < 12; ++k) smp[base + k] = smp[base + k] * r2;
      }
    }
    const double* lf = smp.data() + 13;  // pose, vel, acc (4 each)
    const double* rf = smp.data() + 25;
    const double yaw_l = lf[3], yaw_r = rf[3];
    const double yaw_p = yaw_r + wrap_angle(yaw_l - yaw_r) / 2;  // footsteps.mean_heading
    Vec xdot(N_TASK), xddot(N_TASK);
    xdot << smp[3], smp[4], smp[5], lf[4], lf[5], lf[6], 0.0, 0.0, lf[7], rf[4], rf[5], rf[6], 0.0,
        0.0, rf[7], 0.0, 0.0, 0.5 * (lf[7] + rf[7]);
    xddot << smp[6], smp[7], smp[8], lf[8], lf[9], lf[10], 0.0, 0.0, lf[11], rf[8], rf[9], rf[10],
        0.0, 0.0, rf[11], 0.0, 0.0, 0.5 * (lf[11] + rf[11]);
    for (int k = 0; k < 3; ++k) {
      xdot[k] = xdot[k] + offsets[3 + k];
      xddot[k] = xddot[k] + offsets[6 + k];
    }
    const Vec3 p_com(smp[0] + offsets[0], smp[1] + offsets[1], smp[2] + offsets[2]);
    RowMat3 R_p;
    if (!pelvis) {
      R_p = rot_z(yaw_p);
    } else {  // walker.pelvis_rotation
      const double yaw_rate = 0.5 * (lf[7] + rf[7]);
      const double pitch = offsets[9], roll = offsets[10], dp = offsets[11], dr = offsets[12];
      const RowMat3 Rz = rot_z(yaw_p);
      const double cp = std::cos(pitch), sp = std::sin(pitch), cr = std::cos(roll),
                   sr = std::sin(roll);
      RowMat3 Ry, Rx;
      Ry << cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp;
      Rx << 1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr;
      const RowMat3 Rzy = Rz * Ry;
      const Vec3 e_y = Rz.col(1), e_x = Rzy.col(0);
      const Vec3 w = dp * e_y + dr * e_x;
      const Vec3 w_zy = Vec3(0.0, 0.0, yaw_rate) + dp * e_y;
      const Vec3 wd = dp * Vec3(0.0, 0.0, yaw_rate).cross(e_y) + dr * w_zy.cross(e_x);
      R_p = Rzy * Rx;
      for (int k = 0; k < 3; ++k) {
        xdot[15 + k] = xdot[15 + k] + w[k];
        xddot[15 + k] = xddot[15 + k] + wd[k];
      }
    }
    const double alpha = left_load_fraction(static_cast<int>(phase[3]), lf, rf, smp.data() + 9);
    const Solution s = solve_targets(p_com, Vec3(lf[0], lf[1], lf[2]), rot_z(yaw_l),
                                     Vec3(rf[0], rf[1], rf[2]), rot_z(yaw_r), R_p, xdot, xddot,
                                     alpha);
    const int n = model_.nv - 6;
    Vec ctrl(n);
    for (int k = 0; k < n; ++k)
      ctrl[k] = s.q[7 + k] + (kv_[k] * s.v[6 + k] + s.tau[k]) / kp_[k];
    return py::make_tuple(Vec(smp), s.q, s.v, s.a, s.residual, s.limited, s.tau, ctrl);
  }

 private:
  struct Solution {
    Vec q, v, a;
    double residual;
    bool limited;
    Vec tau;
  };

  Solution solve_targets(const Vec3& p_com, const Vec3& p_l, const RowMat3& R_l, const Vec3& p_r,
                         const RowMat3& R_r, const RowMat3& R_p, const Vec& xdot,
                         const Vec& xddot, double alpha) {
    const int nv = model_.nv;
    Vec q = q_;
    Vec dq = Vec::Zero(nv);
    for (int it = 0; it < iterations_; ++it) {
      if (it > 0 || !kin_valid_) kinematics(q);
      dq.head<N_TASK>() = solve_tasks(errors(p_com, p_l, R_l, p_r, R_r, R_p));
      pinocchio::integrate(model_, q, dq, q_next_);
      q = q_next_;
    }
    if (!q.allFinite()) {
      kin_valid_ = false;
      Vec nan = Vec::Constant(nv, NAN);
      return {q_, nan, nan, INFINITY, false, Vec::Constant(nv - 6, NAN)};
    }
    auto legs = q.segment(leg_q0_, q_lo_.size());
    bool limited = ((legs - q_lo_).minCoeff() < 0.0) || ((q_hi_ - legs).minCoeff() < 0.0);
    if (limited) legs = legs.cwiseMax(q_lo_).cwiseMin(q_hi_);
    kinematics(q);
    kin_valid_ = true;
    Vec err = errors(p_com, p_l, R_l, p_r, R_r, R_p);
    double residual = std::sqrt(err.dot(err));
    Vec v = Vec::Zero(nv), a = Vec::Zero(nv);
    v.head<N_TASK>() = solve_tasks(xdot);
    a.head<N_TASK>() = solve_tasks(xddot - drift(q, v));
    q_ = q;
    Vec tau = feedforward_ ? feedforward(q, v, a, alpha) : Vec::Zero(nv - 6);
    return {q, v, a, residual, limited, tau};
  }

  static RowMat3 rot_z(double yaw) {  // control.ik.rot_z
    const double c = std::cos(yaw), s = std::sin(yaw);
    RowMat3 R;
    R << c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0;
    return R;
  }

  static void min_jerk(double s, double& h, double& dh, double& ddh) {  // swing._min_jerk_at
    s = std::min(std::max(s, 0.0), 1.0);
    const double s2 = s * s;
    h = s2 * s * (10 - 15 * s + 6 * s2);
    dh = 30 * s2 * ((1 - s) * (1 - s));
    ddh = 60 * s * (1 - s) * (1 - 2 * s);
  }

  // swing.swing_at_floats: the swinging sole's pose, velocity, acceleration into out[0..11]
  static void swing(const double* from, const double* to, double s, double duration,
                    double height, double delay, double* out) {
    const double d0 = to[0] - from[0], d1 = to[1] - from[1], d2 = to[2] - from[2];
    const double d3 = wrap_angle(to[3] - from[3]);
    const double span = 1.0 - 2.0 * delay;
    double hh, dhh, ddhh, hv, dhv, ddhv;
    min_jerk((s - delay) / span, hh, dhh, ddhh);
    min_jerk(s, hv, dhv, ddhv);
    const double sc = std::min(std::max(s, 0.0), 1.0);
    const double bump = 64 * std::pow(sc, 3.0) * std::pow(1 - sc, 3.0);
    const double dbump = 192 * (sc * sc) * ((1 - sc) * (1 - sc)) * (1 - 2 * sc);
    const double ddbump = 384 * sc * (1 - sc) * (5 * sc * sc - 5 * sc + 1);
    const double v_scale = span * duration, a_scale = std::pow(span * duration, 2.0);
    out[0] = from[0] + d0 * hh;
    out[1] = from[1] + d1 * hh;
    out[2] = from[2] + d2 * hv + height * bump;
    out[3] = from[3] + d3 * hh;
    out[4] = d0 * dhh / v_scale;
    out[5] = d1 * dhh / v_scale;
    out[6] = (d2 * dhv + height * dbump) / duration;
    out[7] = d3 * dhh / v_scale;
    out[8] = d0 * ddhh / a_scale;
    out[9] = d1 * ddhh / a_scale;
    out[10] = (d2 * ddhv + height * ddbump) / std::pow(duration, 2.0);
    out[11] = d3 * ddhh / a_scale;
  }

  // WalkingReference._sample_in (Phase.evaluate_floats and the soles) at time t
  static Eigen::Matrix<double, 37, 1> sample(const CRef<Vec>& ph, double t) {
    Eigen::Matrix<double, 37, 1> o;
    const double tau = t - ph[0], duration = ph[1], w = ph[2];
    const double ch = std::cosh(w * tau), sh = std::sinh(w * tau);
    const double t2 = tau * tau, t3 = t2 * tau, w2 = w * w;
    double ev[10];
    for (int k = 0; k < 2; ++k) {
      const double b4 = ph[5 + k], b3 = ph[7 + k], b2 = ph[9 + k], b1 = ph[11 + k],
                   b0 = ph[13 + k];
      const double k1 = ph[15 + k], k2 = ph[17 + k], q2 = ph[19 + k], q1 = ph[21 + k],
                   q0 = ph[23 + k];
      ev[k] = k1 * ch + (k2 / w) * sh + b4 * t2 * t2 + b3 * t3 + q2 * t2 + q1 * tau + q0;
      ev[2 + k] = w * k1 * sh + k2 * ch + 4 * b4 * t3 + 3 * b3 * t2 + 2 * q2 * tau + q1;
      ev[4 + k] = w2 * k1 * ch + w * k2 * sh + 12 * b4 * t2 + 6 * b3 * tau + 2 * q2;
      ev[6 + k] = b4 * t2 * t2 + b3 * t3 + b2 * t2 + b1 * tau + b0;
      ev[8 + k] = 4 * b4 * t3 + 3 * b3 * t2 + 2 * b2 * tau + b1;
    }
    const double z = ph[43];
    const double head[13] = {ev[0], ev[1], z,   ev[2], ev[3], 0.0,  ev[4],
                             ev[5], 0.0,   ev[6], ev[7], ev[8], ev[9]};
    for (int k = 0; k < 13; ++k) o[k] = head[k];
    const int swing_side = static_cast<int>(ph[4]);
    for (int side = 0; side < 2; ++side) {  // left, right
      const double* from = ph.data() + (side == 0 ? 25 : 33);
      const double* to = ph.data() + (side == 0 ? 29 : 37);
      double* out = o.data() + 13 + 12 * side;
      if (swing_side == side + 1) {
        swing(from, to, tau / duration, duration, ph[41], ph[42], out);
      } else {
        for (int k = 0; k < 4; ++k) out[k] = from[k];
        for (int k = 4; k < 12; ++k) out[k] = 0.0;
      }
    }
    return o;
  }

  void kinematics(const Vec& q) {
    // (no updateFramePlacements: getFrameJacobian below sets the three frames' oMf it reads,
    // by the same expression, oMi[parent] * placement; no other frame is read)
    pinocchio::computeJointJacobians(model_, data_, q);
    jac_.topRows<3>() = pinocchio::jacobianCenterOfMass(model_, data_, false);
    Mat& J = frame_jac_;  // zeroed first: getFrameJacobian fills the supporting joints only
    J.setZero();
    pinocchio::getFrameJacobian(model_, data_, fid_l_, LWA, J);
    jac_.middleRows<6>(3) = J;
    J.setZero();
    pinocchio::getFrameJacobian(model_, data_, fid_r_, LWA, J);
    jac_.middleRows<6>(9) = J;
    J.setZero();
    pinocchio::getFrameJacobian(model_, data_, fid_p_, LWA, J);
    jac_.middleRows<3>(15) = J.bottomRows<3>();  // the pelvis: angular rows only
    com_ = data_.com[0];
    const auto &lf = data_.oMf[fid_l_], &rf = data_.oMf[fid_r_], &pf = data_.oMf[fid_p_];
    p_lf_ = lf.translation();
    rt_lf_ = lf.rotation().transpose();
    p_rf_ = rf.translation();
    rt_rf_ = rf.rotation().transpose();
    rt_pf_ = pf.rotation().transpose();
    lu_.compute(jac_.leftCols<N_TASK>());
    Vec piv = lu_.matrixLU().diagonal().cwiseAbs();
    singular_ = !(piv.minCoeff() >= singular_ratio_ * piv.maxCoeff());
  }

  Vec errors(const Vec3& p_com, const Vec3& p_l, const RowMat3& R_l, const Vec3& p_r,
             const RowMat3& R_r, const RowMat3& R_p) const {
    Vec e(N_TASK);
    e.segment<3>(0) = p_com - com_;
    e.segment<3>(3) = p_l - p_lf_;
    e.segment<3>(6) = pinocchio::log3(Mat3(R_l * rt_lf_));
    e.segment<3>(9) = p_r - p_rf_;
    e.segment<3>(12) = pinocchio::log3(Mat3(R_r * rt_rf_));
    e.segment<3>(15) = pinocchio::log3(Mat3(R_p * rt_pf_));
    return e;
  }

  Vec solve_tasks(const Vec& rhs) const {
    if (!singular_) return lu_.solve(rhs);
    Mat js = jac_.leftCols<N_TASK>();
    Mat A = js.transpose() * js + damping_ * Mat::Identity(N_TASK, N_TASK);
    return A.lu().solve(js.transpose() * rhs);
  }

  Vec drift(const Vec& q, const Vec& v) {
    Vec out(N_TASK);
    pinocchio::centerOfMass(model_, data_, q, v, zero_nv_, false);
    out.segment<3>(0) = data_.acom[0];
    int k = 0;
    for (int fid : {fid_l_, fid_r_}) {
      auto acc = pinocchio::getFrameClassicalAcceleration(model_, data_, fid, LWA);
      out.segment<3>(3 + 6 * k) = acc.linear();
      out.segment<3>(6 + 6 * k) = acc.angular();
      ++k;
    }
    out.segment<3>(15) = pinocchio::getFrameClassicalAcceleration(model_, data_, fid_p_, LWA).angular();
    return out;
  }

  Vec feedforward(const Vec& q, const Vec& v, const Vec& a, double alpha) {
    Vec tau = pinocchio::rnea(model_, data_ff_, q, v, a);
    tau += model_.damping.cwiseProduct(v);
    const auto jl = jac_.middleRows<6>(3);  // views of the IK's sole Jacobians at q
    const auto jr = jac_.middleRows<6>(9);
    Eigen::Matrix<double, 6, 6> al = jl.leftCols<6>().transpose(), ar = jr.leftCols<6>().transpose();
    Eigen::Matrix<double, 6, 1> tb = tau.head<6>(), fl = Eigen::Matrix<double, 6, 1>::Zero(),
                                fr = Eigen::Matrix<double, 6, 1>::Zero();
    if (alpha >= 1.0 - eps_load_) {
      fl = al.partialPivLu().solve(tb);
    } else if (alpha <= eps_load_) {
      fr = ar.partialPivLu().solve(tb);
    } else {
      Eigen::Matrix<double, 6, 6> m = alpha * (al * al.transpose()) + (1.0 - alpha) * (ar * ar.transpose());
      Eigen::Matrix<double, 6, 1> y = m.partialPivLu().solve(tb);
      fl = alpha * (al.transpose() * y);
      fr = (1.0 - alpha) * (ar.transpose() * y);
    }
    Vec out = tau - jl.transpose() * fl - jr.transpose() * fr;
    return out.tail(model_.nv - 6);
  }

  pinocchio::Model model_;
  pinocchio::Data data_, data_ff_;
  int fid_l_, fid_r_, fid_p_, leg_q0_;
  Vec q_lo_, q_hi_;
  int iterations_;
  double damping_, singular_ratio_;
  bool feedforward_;
  double eps_load_;  // mahru_gym.control.feedforward.EPS: a load fraction this close to 0 or 1
  Vec q_, zero_nv_, q_next_;
  Mat jac_, frame_jac_;
  Eigen::PartialPivLU<Mat> lu_;
  bool singular_ = false, kin_valid_ = false;
  Vec kp_, kv_;
  Vec3 com_, p_lf_, p_rf_;
  Mat3 rt_lf_, rt_rf_, rt_pf_;
};

// The env's estimator (mahru_gym.envs.observations.Estimator.kinematics and the frames of its
// ft_zmp): forward kinematics of the nominal model from the encoders and the IMU, in one call.
class EstimatorCore {
 public:
  EstimatorCore(const std::string& model_str, const Eigen::VectorXi& leg_q,
                const Eigen::VectorXi& leg_v, int fid_l, int fid_r, int ft_l, int ft_r,
                const Vec3& foot_com_l, const Vec3& foot_com_r, double foot_weight_l,
                double foot_weight_r)
      : leg_q_(leg_q), leg_v_(leg_v), fid_{fid_l, fid_r}, ft_{ft_l, ft_r},
        foot_com_{foot_com_l, foot_com_r}, foot_weight_{foot_weight_l, foot_weight_r} {
    model_.loadFromString(model_str);
    data_ = pinocchio::Data(model_);
    if (model_.nq < 7 || model_.nv < 6) throw std::invalid_argument("the model needs a free flyer");
    if (leg_q.size() != leg_v.size()) throw std::invalid_argument("leg_q and leg_v differ in size");
    for (int k = 0; k < leg_q.size(); ++k)
      if (leg_q[k] < 7 || leg_q[k] >= model_.nq || leg_v[k] < 6 || leg_v[k] >= model_.nv)
        throw std::invalid_argument("a leg index is outside the model's q or v");
    for (int f : {fid_l, fid_r, ft_l, ft_r})
      if (f < 0 || f >= static_cast<int>(model_.nframes))
        throw std::invalid_argument("a frame id is outside the model's frames");
    q_ = Vec::Zero(model_.nq);
    v_ = Vec::Zero(model_.nv);
  }

  // -> (48,): CoM (3), CoM velocity (3), per sole (left, right) position (3), yaw, linear
  // velocity (3) of the frame origin in world axes; per ankle F/T site (left, right) its
  // rotation (9, row-major) and position (3) and the foot's CoM x, y (2), world axes
  Vec kinematics(const CRef<Vec>& q_rest, const CRef<Eigen::Vector4d>& quat_wxyz,
                 const CRef<Vec3>& gyro, const CRef<Vec>& q_leg, const CRef<Vec>& qd_leg) {
    if (q_rest.size() != model_.nq) throw std::invalid_argument("q_rest has the wrong size");
    if (q_leg.size() != leg_q_.size() || qd_leg.size() != leg_q_.size())
      throw std::invalid_argument("q_leg / qd_leg have the wrong size");
    q_ = q_rest;
    q_.head<3>().setZero();
    q_[3] = quat_wxyz[1];
    q_[4] = quat_wxyz[2];
    q_[5] = quat_wxyz[3];
    q_[6] = quat_wxyz[0];
    v_.setZero();
    v_.segment<3>(3) = gyro;  // free-flyer angular velocity in the base (IMU) frame
    for (int k = 0; k < leg_q_.size(); ++k) {
      q_[leg_q_[k]] = q_leg[k];
      v_[leg_v_[k]] = qd_leg[k];
    }
    pinocchio::centerOfMass(model_, data_, q_, v_, false);  // first-order kinematics inside
    Vec out(48);
    out.segment<3>(0) = data_.com[0];
    out.segment<3>(3) = data_.vcom[0];
    for (int k = 0; k < 2; ++k) {
      const auto& oMf = pinocchio::updateFramePlacement(model_, data_, fid_[k]);
      const auto& r = oMf.rotation();
      out.segment<3>(6 + 7 * k) = oMf.translation();
      out[9 + 7 * k] = std::atan2(r(1, 0), r(0, 0));
      out.segment<3>(10 + 7 * k) = pinocchio::getFrameVelocity(model_, data_, fid_[k], LWA).linear();
    }
    for (int k = 0; k < 2; ++k) {
      const auto& oMf = pinocchio::updateFramePlacement(model_, data_, ft_[k]);
      const RowMat3 r = oMf.rotation();
      const Vec3 p = oMf.translation();
      const Vec3 c = p + oMf.rotation() * foot_com_[k];
      out.segment<9>(20 + 14 * k) = Eigen::Map<const Eigen::Matrix<double, 9, 1>>(r.data());
      out.segment<3>(29 + 14 * k) = p;
      out.segment<2>(32 + 14 * k) = c.head<2>();
    }
    return out;
  }

  // The whole observation of mahru_gym.envs.observations.Estimator.observe (its kinematics,
  // F/T ZMP and `observe`) in one call, the same expressions in the same order:
  //   sensed (49): quat_wxyz 4, gravity direction 3, gyro 3, accel 3, q_leg 12, qd_leg 12,
  //     ankle forces 6 (left xyz, right xyz), ankle torques 6 (the noisy sensor frame);
  //   left_foot, right_foot (4): the planned soles (x, y, z, yaw); com (3), com_vel (>= 2),
  //     zmp (>= 2): the reference sample's;
  //   scalars (17): support (0 double, 1 left, 2 right), stance side (0 left, 1 right), the true
  //     stance sole x, y, yaw, whether the simulator's F/T ZMP is there (1) or not (0: no foot
  //     loaded) and its x, y, the true CoM x, y and its velocity x, y, the gait phase, the
  //     robot's weight [N], the command (3);
  //   prev_action (n); zmp_estimated: the observation's ZMP from `sensed` in the estimated frames
  //     (observation version >= 1), else the simulator's relative to the true stance sole.
  // -> (obs (45 + 26 + n,) float32, clipped; aux (10,): com_error_m (2), com_vel_error (2), the
  //     true ZMP x, y (NaN, NaN where the scalars' flag says no ZMP), plan_sole (4))
  py::tuple observe(const CRef<Vec>& q_rest, const CRef<Vec>& sensed, const CRef<Vec>& left_foot,
                    const CRef<Vec>& right_foot, const CRef<Vec>& com, const CRef<Vec>& com_vel,
                    const CRef<Vec>& zmp, const CRef<Vec>& scalars, const CRef<Vec>& prev_action,
                    bool zmp_estimated) {
    Eigen::VectorXf obs;
    Vec aux;
    observe_into(q_rest, sensed, left_foot, right_foot, com, com_vel, zmp, scalars, prev_action,
                 zmp_estimated, obs, aux);
    return py::make_tuple(obs, aux);
  }

  // the simulator's sensors and frames for `observe_sim`: the `sensordata` addresses of
  // sim.sensors.SensorReader (46: IMU quaternion 4, gyro 3, accelerometer 3, leg encoders 12, leg
  // joint velocities 12, ankle forces 6 and torques 6, left then right), the sole sites (left,
  // right) and the bodies whose speed is the env's foot slip (left, right), checked against the
  // model's sizes
  void bind_sim(const Eigen::VectorXi& sensor_adr, const Eigen::Vector2i& sole_sites,
                const Eigen::Vector2i& slip_bodies, int nsensordata, int nsite, int nbody) {
    const int n_leg = static_cast<int>(leg_q_.size());
    if (sensor_adr.size() != 10 + 2 * n_leg + 12)
      throw std::invalid_argument("sensor_adr has the wrong size");
    for (int k = 0; k < sensor_adr.size(); ++k)
      if (sensor_adr[k] < 0 || sensor_adr[k] >= nsensordata)
        throw std::invalid_argument("a sensor address is outside the model's sensordata");
    for (int k = 0; k < 2; ++k)
      if (sole_sites[k] < 0 || sole_sites[k] >= nsite || slip_bodies[k] < 1 ||
          slip_bodies[k] >= nbody)
        throw std::invalid_argument("a site or body id is outside the model's");
    sensor_adr_ = sensor_adr;
    sole_site_ = sole_sites;
    slip_body_ = slip_bodies;
    sim_sizes_ << nsensordata, nsite, nbody;
  }

  // The env's whole observation step on the simulator's data (`MahruWalkEnv._observe` with
  // `native_ik`): the sensor read (`SensorReader.read`), the noise and IMU tilt bias
  // (`add_sensor_noise`, the noise drawn by the caller: `noise` (45) or empty without sensor
  // noise), the stance sole (`left_load_fraction`, `stance_side`) and its true pose (its site),
  // `observe` and the feet's horizontal velocities for the slip, the same expressions in
  // the same order.
  //   tick (13): support (0 double, 1 left, 2 right), whether the simulator's F/T ZMP is there
  //     and its x, y, the true CoM x, y and its velocity x, y, the gait phase, the robot's
  //     weight [N], the command (3);
  //   bias (2): the IMU tilt (roll, pitch) [rad]; tilt: its quaternion (4,)
  //     (`observations.tilt_quaternion`), empty for none; obs_v1: observation version >= 1.
  // -> (obs, aux as `observe`'s; slip (4,): per foot (left, right) the horizontal velocity x,
  //     y of its body [m/s] (mj_objectVelocity, world), which the env sums for the loaded ones)
  py::tuple observe_sim(std::uintptr_t m_addr, std::uintptr_t d_addr, const CRef<Vec>& q_rest,
                        const CRef<Vec>& noise, const CRef<Eigen::Vector2d>& bias,
                        const CRef<Vec>& tilt, bool obs_v1,
                        const CRef<Vec>& left_foot, const CRef<Vec>& right_foot,
                        const CRef<Vec>& com, const CRef<Vec>& com_vel, const CRef<Vec>& zmp,
                        const CRef<Vec>& tick, const CRef<Vec>& prev_action) {
    const mjModel* m = reinterpret_cast<const mjModel*>(m_addr);
    const mjData* d = reinterpret_cast<const mjData*>(d_addr);
    if (sensor_adr_.size() == 0) throw std::invalid_argument("bind_sim first");
    if (m == nullptr || m->nsensordata != sim_sizes_[0] || m->nsite != sim_sizes_[1] ||
        m->nbody != sim_sizes_[2])
      throw std::invalid_argument("the model's sizes are not those bind_sim was given");
    const int n_leg = static_cast<int>(leg_q_.size());
    if (noise.size() != 0 && noise.size() != 9 + 2 * n_leg + 12)
      throw std::invalid_argument("noise must have one entry per sensed value (45) or none");
    if (tilt.size() != 0 && tilt.size() != 4)
      throw std::invalid_argument("tilt must have 4 entries or none");
    if (tick.size() != 13) throw std::invalid_argument("tick must have 13 entries");
    if (left_foot.size() < 4 || right_foot.size() < 4 || zmp.size() < 2)
      throw std::invalid_argument("a reference array is too short");
    const double* sd = d->sensordata;
    Vec x(13 + 2 * n_leg + 12);  // `observe`'s sensed block
    double quat[4];
    for (int k = 0; k < 4; ++k) quat[k] = sd[sensor_adr_[k]];
    for (int k = 0; k < 6; ++k) x[7 + k] = sd[sensor_adr_[4 + k]];  // gyro, accel
    for (int k = 0; k < 2 * n_leg + 12; ++k) x[13 + k] = sd[sensor_adr_[10 + k]];
    double grav[3];
    gravity_in_frame(quat, grav);
    if (noise.size() != 0) {  // add_sensor_noise
      if (obs_v1) {
        if (tilt.size() == 4) {  // observations.tilted
          const double q0[4] = {quat[0], quat[1], quat[2], quat[3]};
          mju_mulQuat(quat, q0, tilt.data());
        }
        gravity_in_frame(quat, grav);
        for (int k = 0; k < 3; ++k) grav[k] = grav[k] + noise[k];
      } else {
        const double b[3] = {bias[1], -bias[0], 0.0};
        for (int k = 0; k < 3; ++k) grav[k] = (grav[k] + b[k]) + noise[k];
      }
      for (int k = 0; k < 6 + 2 * n_leg + 12; ++k) x[7 + k] = x[7 + k] + noise[3 + k];
    }
    for (int k = 0; k < 4; ++k) x[k] = quat[k];
    for (int k = 0; k < 3; ++k) x[4 + k] = grav[k];
    const int support = static_cast<int>(tick[0]);
    const double alpha =
        left_load_fraction(support, left_foot.data(), right_foot.data(), zmp.data());
    const int side = support == 1 ? 0 : support == 2 ? 1 : (alpha >= 0.5 ? 0 : 1);  // stance_side
    const int sid = sole_site_[side];
    const double* sr = d->site_xmat + 9 * sid;
    Vec sc(17);
    sc << tick[0], side, d->site_xpos[3 * sid], d->site_xpos[3 * sid + 1],
        std::atan2(sr[3], sr[0]), tick[1], tick[2], tick[3], tick[4], tick[5], tick[6], tick[7],
        tick[8], tick[9], tick[10], tick[11], tick[12];
    Eigen::VectorXf obs;
    Vec aux;
    observe_into(q_rest, x, left_foot, right_foot, com, com_vel, zmp, sc, prev_action, obs_v1, obs,
                 aux);
    Vec slip(4);
    for (int k = 0; k < 2; ++k) {  // the env's `_slip`
      double v6[6];
      mj_objectVelocity(m, d, mjOBJ_BODY, slip_body_[k], v6, 0);
      slip[2 * k] = v6[3];
      slip[2 * k + 1] = v6[4];
    }
    return py::make_tuple(obs, aux, slip);
  }

 private:
  void observe_into(const CRef<Vec>& q_rest, const CRef<Vec>& sensed, const CRef<Vec>& left_foot,
                    const CRef<Vec>& right_foot, const CRef<Vec>& com, const CRef<Vec>& com_vel,
                    const CRef<Vec>& zmp, const CRef<Vec>& scalars, const CRef<Vec>& prev_action,
                    bool zmp_estimated, Eigen::VectorXf& out, Vec& aux) {
    const int n_leg = static_cast<int>(leg_q_.size());
    if (sensed.size() != 4 + 3 + 3 + 3 + 2 * n_leg + 12)
      throw std::invalid_argument("sensed has the wrong size");
    if (left_foot.size() < 4 || right_foot.size() < 4 || com.size() < 3 || com_vel.size() < 2 ||
        zmp.size() < 2)
      throw std::invalid_argument("a reference array is too short");
    if (scalars.size() != 17) throw std::invalid_argument("scalars must have 17 entries");
    const int o_q = 13, o_qd = 13 + n_leg, o_f = 13 + 2 * n_leg, o_t = o_f + 6;
    const Vec k = kinematics(q_rest, sensed.segment<4>(0), sensed.segment<3>(7),
                             sensed.segment(o_q, n_leg), sensed.segment(o_qd, n_leg));
    const int support = static_cast<int>(scalars[0]), side = static_cast<int>(scalars[1]);
    if (support < 0 || support > 2 || (side != 0 && side != 1))
      throw std::invalid_argument("support or side out of range");
    const auto& plan = side == 0 ? left_foot : right_foot;
    const auto& other = side == 0 ? right_foot : left_foot;
    const double px = plan[0], py = plan[1], pz = plan[2], pyaw = plan[3];
    const double pc = std::cos(pyaw), ps = std::sin(pyaw);
    const int so = 6 + 7 * side;  // the measured stance sole in `k`
    const double mx = k[so], my = k[so + 1], mz = k[so + 2], yaw_s = k[so + 3];
    const double mc = std::cos(yaw_s), ms = std::sin(yaw_s);
    const double cx = k[0], cy = k[1], cz = k[2], wx = k[3], wy = k[4], wz = k[5];
    const double sx = k[so + 4], sy = k[so + 5], sz = k[so + 6];
    const double dx = cx - mx, dy = cy - my, vx = wx - sx, vy = wy - sy;
    const double tx = scalars[2], ty = scalars[3], tyaw = scalars[4];
    const double tc = std::cos(tyaw), ts = std::sin(tyaw);
    double zt[2] = {NAN, NAN};  // the true ZMP rel. the true stance sole
    const bool has_true = scalars[5] != 0.0;
    if (has_true) into(tc, ts, scalars[6] - tx, scalars[7] - ty, zt);
    double zo[2] = {0.0, 0.0};
    bool has_obs = has_true;
    if (!zmp_estimated) {
      if (has_true) zo[0] = zt[0], zo[1] = zt[1];
    } else {
      double z[2];
      has_obs = ft_zmp(k, sensed, o_f, o_t, z);
      if (has_obs) into(mc, ms, z[0] - mx, z[1] - my, zo);
    }
    double com_plan[3], cvp[2], zp[2], op[2], tmp[2];
    into(pc, ps, com[0] - px, com[1] - py, com_plan);
    com_plan[2] = com[2] - pz;
    into(pc, ps, com_vel[0], com_vel[1], cvp);
    into(pc, ps, zmp[0] - px, zmp[1] - py, zp);
    into(pc, ps, other[0] - px, other[1] - py, op);
    const double two_pi_phase = 2 * M_PI * scalars[12];
    const double weight = scalars[13];
    const int n_act = static_cast<int>(prev_action.size());
    Vec obs(71 + n_act);
    obs.segment<3>(0) = sensed.segment<3>(4);
    obs.segment<3>(3) = sensed.segment<3>(7);
    for (int i = 0; i < 3; ++i) obs[6 + i] = sensed[10 + i] / GRAVITY;
    obs.segment(9, n_leg) = sensed.segment(o_q, n_leg);
    obs.segment(9 + n_leg, n_leg) = sensed.segment(o_qd, n_leg);
    int o = 9 + 2 * n_leg;
    for (int i = 0; i < 6; ++i) obs[o + i] = sensed[o_f + i] / weight;
    const double tw = 0.1 * weight;
    for (int i = 0; i < 6; ++i) obs[o + 6 + i] = sensed[o_t + i] / tw;
    o += 12;
    obs[o++] = zo[0];
    obs[o++] = zo[1];
    into(mc, ms, dx, dy, tmp);
    obs[o++] = tmp[0];
    obs[o++] = tmp[1];
    obs[o++] = cz - mz;
    into(mc, ms, vx, vy, tmp);
    obs[o++] = tmp[0];
    obs[o++] = tmp[1];
    obs[o++] = wz - sz;
    for (double x : com_plan) obs[o++] = x;
    for (double x : cvp) obs[o++] = x;
    for (double x : zp) obs[o++] = x;
    for (double x : op) obs[o++] = x;
    obs[o++] = wrap_angle(other[3] - pyaw);
    obs[o++] = std::sin(two_pi_phase);
    obs[o++] = std::cos(two_pi_phase);
    for (int i = 0; i < 3; ++i) obs[o++] = i == support ? 1.0 : 0.0;
    for (int i = 0; i < 3; ++i) obs[o++] = scalars[14 + i];
    if (o != 71) throw std::logic_error("observation layout");
    obs.tail(n_act) = prev_action;
    // NaN -> 0, the rest clipped to +-OBS_BOUND in float64, then cast (as `observe`)
    out.resize(obs.size());
    for (int i = 0; i < obs.size(); ++i) {
      const double x = obs[i];
      out[i] = static_cast<float>(std::isnan(x) ? 0.0 : std::min(std::max(x, -OBS_BOUND), OBS_BOUND));
    }
    aux.resize(10);
    double kp[2], kv[2];
    into(tc, ts, scalars[8] - tx, scalars[9] - ty, kp);
    into(tc, ts, scalars[10], scalars[11], kv);
    aux << kp[0] - com_plan[0], kp[1] - com_plan[1], kv[0] - cvp[0], kv[1] - cvp[1], zt[0], zt[1],
        px, py, pc, ps;
  }

  // sim.sensors.gravity_in_frame
  static void gravity_in_frame(const double* q, double* out) {
    const double w = q[0], x = q[1], y = q[2], z = q[3];
    const double r0 = 2 * (x * z - w * y), r1 = 2 * (y * z + w * x), r2 = 1 - 2 * (x * x + y * y);
    const double n = -std::max(std::sqrt(r0 * r0 + r1 * r1 + r2 * r2), 1e-12);
    out[0] = r0 / n;
    out[1] = r1 / n;
    out[2] = r2 / n;
  }

  static constexpr double GRAVITY = 9.81, OBS_BOUND = 100.0;

  // a world-plane vector (x, y) in the yaw frame with cos / sin (c, s): `observations._into`
  static void into(double c, double s, double x, double y, double* out) {
    out[0] = c * x + s * y;
    out[1] = -s * x + c * y;
  }


  // `sim.measure.zmp_of_feet` on the sensed wrenches in the frames of `kinematics`' output `k`
  // (`Estimator.ft_zmp`); false if no foot carries FZ_MIN_N
  bool ft_zmp(const Vec& k, const CRef<Vec>& sensed, int o_f, int o_t, double* out) const {
    ZmpOfFeet sum;
    for (int f = 0; f < 2; ++f) {
      const double* r = k.data() + 20 + 14 * f;  // then the position (3) and the foot's CoM
      sum.add(r, sensed.data() + o_f + 3 * f, sensed.data() + o_t + 3 * f, r + 9, r + 12,
              foot_weight_[f], k[8 + 7 * f]);
    }
    return sum.zmp(out);
  }

  pinocchio::Model model_;
  pinocchio::Data data_;
  Eigen::VectorXi leg_q_, leg_v_;
  int fid_[2], ft_[2];
  Vec3 foot_com_[2];
  double foot_weight_[2];
  Vec q_, v_;
  Eigen::VectorXi sensor_adr_;
  Eigen::Vector2i sole_site_, slip_body_;
  Eigen::Vector3i sim_sizes_;
};

// The physics segments and the measurement of mahru_gym.sim.session.WalkSession on MuJoCo's C
// API (`_advance`, `_measure`, the state part of `_check`), on the session's own mjModel and
// mjData (their `_address`): the same MuJoCo calls and the same float expressions in the same
// order (`sim.measure.zmp_of_feet`, the pelvis yaw and tilt), so the results are the Python
// path's bit for bit (tests/test_native.py).
class SimCore {
 public:
  // the ids of `sim.measure.FootWrenchSensors` (left, right) and the pelvis body
  SimCore(int root_body, const Eigen::Vector2i& site_ids, const Eigen::Vector2i& sole_ids,
          const Eigen::Vector2i& force_adr, const Eigen::Vector2i& torque_adr,
          const Eigen::Vector2i& foot_body_ids, const Eigen::Vector2d& foot_mass, int nbody,
          int nsite, int nsensordata)
      : root_(root_body), site_(site_ids), sole_(sole_ids), force_(force_adr),
        torque_(torque_adr), foot_(foot_body_ids), foot_mass_(foot_mass), nbody_(nbody),
        nsite_(nsite), nsensordata_(nsensordata) {
    auto in = [](int x, int n) { return 0 <= x && x < n; };
    bool ok = in(root_body, nbody);
    for (int k = 0; k < 2; ++k)
      ok = ok && in(site_ids[k], nsite) && in(sole_ids[k], nsite) && in(foot_body_ids[k], nbody) &&
           in(force_adr[k], nsensordata - 2) && in(torque_adr[k], nsensordata - 2);
    if (!ok) throw std::invalid_argument("an id is outside the model's bodies, sites or sensors");
  }

  // `k` physics steps of one segment (`WalkSession._advance`): without substep sensors the
  // sensor stage is off but on the tick's `last` step (a MuJoCo error: mujoco.FatalError)
  void advance(std::uintptr_t m_addr, std::uintptr_t d_addr, int k, bool last,
               bool substep_sensors) {
    mjModel* m = model(m_addr);
    if (k < 1) throw std::invalid_argument("k must be >= 1");
    const int n_off = substep_sensors ? 0 : (last ? k - 1 : k);
    bool ok;
    {
      py::gil_scoped_release nogil;  // as the bindings' mj_step
      ok = guarded_mujoco(m, reinterpret_cast<mjData*>(d_addr), n_off, k - n_off, false);
    }
    if (!ok) raise_mujoco_error();
  }

  // A tick's physics in one segment and its measurement (`WalkSession.step` when nothing
  // splits the tick: no latency, no push, no torque statistics): the servo-target rate
  // `ctrl` (nu) written to `d->ctrl`, `advance(k, last=true)`, then `measure`'s (18,)
  Vec tick(std::uintptr_t m_addr, std::uintptr_t d_addr, const CRef<Vec>& ctrl, int k,
           bool substep_sensors) {
    mjModel* m = model(m_addr);
    if (ctrl.size() != m->nu) throw std::invalid_argument("ctrl must have one entry per actuator");
    mjData* d = reinterpret_cast<mjData*>(d_addr);
    for (int i = 0; i < m->nu; ++i) d->ctrl[i] = ctrl[i];
    advance(m_addr, d_addr, k, true, substep_sensors);
    return measure(m_addr, d_addr);
  }

  // `WalkSession._measure` and the state of `_check` -> (18,): whether a foot carries the
  // ZMP's minimum load (1, else 0) and the ZMP x, y [m] (NaN without), the vertical ground
  // loads (left, right) [N], the CoM (3) and its velocity (3) (`subtree_com`,
  // `subtree_linvel` of the pelvis after mj_subtreeVel), the pelvis position (3), yaw and tilt
  // [rad], whether qpos and qvel are finite (1, else 0), the first of MuJoCo's divergence
  // warnings with a count (mjWARN_BADQPOS, BADQVEL, BADQACC, BADCTRL, in that order), else -1;
  // (a MuJoCo error in mj_subtreeVel: mujoco.FatalError)
  Vec measure(std::uintptr_t m_addr, std::uintptr_t d_addr) {
    mjModel* m = model(m_addr);
    mjData* d = reinterpret_cast<mjData*>(d_addr);
    if (!guarded_mujoco(m, d, 0, 0, true)) raise_mujoco_error();
    Vec out(18);
    const double gz = m->opt.gravity[2];
    ZmpOfFeet sum;
    for (int k = 0; k < 2; ++k)
      out[3 + k] = sum.add(d->site_xmat + 9 * site_[k], d->sensordata + force_[k],
                           d->sensordata + torque_[k], d->site_xpos + 3 * site_[k],
                           d->xipos + 3 * foot_[k], foot_mass_[k] * gz,
                           d->site_xpos[3 * sole_[k] + 2]);
    out[0] = sum.zmp(out.data() + 1) ? 1.0 : 0.0;
    if (out[0] == 0.0) out[1] = out[2] = NAN;
    const int b = root_;
    for (int i = 0; i < 3; ++i) {
      out[5 + i] = d->subtree_com[3 * b + i];
      out[8 + i] = d->subtree_linvel[3 * b + i];
      out[11 + i] = d->xpos[3 * b + i];
    }
    const double* rot = d->xmat + 9 * b;
    out[14] = std::atan2(rot[3], rot[0]);
    out[15] = std::acos(std::min(std::max(rot[8], -1.0), 1.0));
    bool finite = true;
    for (int i = 0; i < m->nq && finite; ++i) finite = std::isfinite(d->qpos[i]);
    for (int i = 0; i < m->nv && finite; ++i) finite = std::isfinite(d->qvel[i]);
    out[16] = finite ? 1.0 : 0.0;
    out[17] = -1.0;
    for (int w : {mjWARN_BADQPOS, mjWARN_BADQVEL, mjWARN_BADQACC, mjWARN_BADCTRL}) {
      if (d->warning[w].number > 0) {
        out[17] = w;
        break;
      }
    }
    return out;
  }

 private:
  // the model at `m_addr`, checked against the sizes the ids were checked for
  mjModel* model(std::uintptr_t m_addr) const {
    mjModel* m = reinterpret_cast<mjModel*>(m_addr);
    if (m == nullptr || m->nbody != nbody_ || m->nsite != nsite_ || m->nsensordata != nsensordata_)
      throw std::invalid_argument("the model is not the one this core was built for");
    return m;
  }

  int root_;
  Eigen::Vector2i site_, sole_, force_, torque_, foot_;
  Eigen::Vector2d foot_mass_;
  int nbody_, nsite_, nsensordata_;
};

PYBIND11_MODULE(ik_core, m) {
  // MujocoFatalError -> mujoco.FatalError (the bindings' own type; a reference kept for good)
  static PyObject* const fatal_error =
      py::object(py::module_::import("mujoco").attr("FatalError")).release().ptr();
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const MujocoFatalError& e) {
      PyErr_SetString(fatal_error, e.what());
    }
  });
  py::class_<IkCore>(m, "IkCore")
      .def(py::init<const std::string&, const Vec&, int, int, int, int, const Vec&, const Vec&,
                    int, double, double, bool, double>())
      .def("reset", &IkCore::reset)
      .def("solve", &IkCore::solve)
      .def("set_servos", &IkCore::set_servos)
      .def("control", &IkCore::control);
  py::class_<EstimatorCore>(m, "EstimatorCore")
      .def(py::init<const std::string&, const Eigen::VectorXi&, const Eigen::VectorXi&, int, int,
                    int, int, const Vec3&, const Vec3&, double, double>())
      .def("kinematics", &EstimatorCore::kinematics)
      .def("observe", &EstimatorCore::observe)
      .def("bind_sim", &EstimatorCore::bind_sim)
      .def("observe_sim", &EstimatorCore::observe_sim);
  py::class_<SimCore>(m, "SimCore")
      .def(py::init<int, const Eigen::Vector2i&, const Eigen::Vector2i&, const Eigen::Vector2i&,
                    const Eigen::Vector2i&, const Eigen::Vector2i&, const Eigen::Vector2d&, int,
                    int, int>())
      .def("advance", &SimCore::advance)
      .def("tick", &SimCore::tick)
      .def("measure", &SimCore::measure);
}
