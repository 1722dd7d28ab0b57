// iiobs's engine: every piece of the teleoperation simulation, written once.
//
// Components (friction, estimators, sensors, channels, runs) are C++ objects behind a C ABI
// (api.cpp). Each declares its parameters and its state once, by name, in its constructor
// (Component::param / Component::state); Python sets and reads them by those names. Random
// numbers never come from here: the owner of a component draws them from seeded streams and
// fills the component's buffers, one row per control step, so that every driver of the same
// run consumes the same numbers.
//
// Pinocchio is reached only through the functions of pinocchio_calls.cpp, on coordinates in
// R^nv (continuous joints as unwrapped angles), so that these files compile without its headers.
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

extern "C" {
std::int64_t iiobs_model_nv(std::int64_t h);
void iiobs_aba(std::int64_t h, const double* q, const double* v, const double* tau, double* a);
void iiobs_rnea(std::int64_t h, const double* q, const double* v, const double* a, double* tau);
void iiobs_gravity(std::int64_t h, const double* q, double* g);
void iiobs_crba(std::int64_t h, const double* q, double* m);
void iiobs_frame_jacobian(std::int64_t h, const double* q, std::int64_t frame, double* jac,
                          double* position);
void iiobs_frame_position(std::int64_t h, const double* q, std::int64_t frame, double* position);
void iiobs_frame_pose_jacobian(std::int64_t h, const double* q, std::int64_t frame, double* jac6,
                               double* position, double* rotation);
void iiobs_frame_placement(std::int64_t h, const double* q, std::int64_t frame, double* position,
                           double* rotation);
}

namespace iiobs {

using Vec = std::vector<double>;
constexpr double NaN = std::numeric_limits<double>::quiet_NaN();
constexpr double Inf = std::numeric_limits<double>::infinity();

// Named parameters (settable) and state (readable, writable through a view) of an object.
struct Component {
  struct Entry {
    std::string name;
    std::function<double*()> data;
    std::function<std::int64_t()> size;
    bool settable;
    std::int64_t required;  // settable size: -1 any, else exactly this
    std::function<void(std::int64_t)> resize;
  };
  std::vector<Entry> entries;
  std::vector<Component*> parts;  // attached components (not owned)

  virtual ~Component() = default;
  virtual const char* type() const = 0;
  virtual std::string check() const { return ""; }  // a settings error, "" when fine

  void param(const char* name, double* x);
  void param(const char* name, Vec* x, std::int64_t required);
  void state(const char* name, double* x);
  void state(const char* name, Vec* x);
  void state(const char* name, std::function<double*()> data, std::function<std::int64_t()> size);
  // 0 done; 1 unknown name; 2 wrong size; 3 not settable
  int set(const std::string& name, const double* v, std::int64_t n);
  double* view(const std::string& name, std::int64_t* size);
  std::string names(bool settable) const;
};

// Joint friction (friction.py): tau_f = -(b v + (Fc + Fs exp(-(v/vs)^2)) tanh(v/ve)).
struct Friction : Component {
  std::int64_t n;
  Vec viscous, coulomb, stiction;
  double stribeck_velocity = 0.1, smoothing_velocity = 0.05;
  explicit Friction(std::int64_t nv);
  const char* type() const override { return "friction"; }
  void add_torque(const double* v, double* out) const;  // out += tau_f(v)
};

// ---- estimators ------------------------------------------------------------------------
// Codes of Estimator::step (0: done). A failed step leaves the state untouched.
enum EstimatorCode : int {
  EST_OK = 0, EST_INPUT_NOT_FINITE = 1, EST_MODEL_NOT_FINITE = 2, EST_OVERFLOW = 3,
  EST_BAD_DT = 5, EST_NEEDS_TRUTH = 6
};

struct Estimator : Component {
  std::int64_t n;
  std::int64_t model;          // Pinocchio handle of the model-based kinds, 0 otherwise
  const Friction* compensation = nullptr;  // friction the model is told of
  Vec offset;                  // torque sensor offset the model is told of (empty: none)
  Vec u_work;
  double failed_joint = -1;  // the joint at fault of the last failed step, -1 if none
  // What a step gives the loop: the estimator's own estimate, or the guard's fallback.
  Vec output;
  // The guard (estimators.cpp; off while guard_velocity is empty): the estimate must explain
  // the measured motion to within guard_velocity (rad/s per joint: |the backward difference
  // minus the estimate|, low-passed with time constant guard_window s) and stay within
  // guard_ceiling (rad/s per joint); else the estimator is reset at the fallback (the backward
  // difference through a first-order low-pass at guard_fallback_hz, within the ceiling) and the
  // fallback is the output for guard_hold s. A failed update (overflow, a model that is not
  // finite) trips it too.
  Vec guard_velocity, guard_ceiling;
  double guard_window = 0.02, guard_hold = 0.5, guard_fallback_hz = 50.0;
  Vec guard_y, guard_fallback, guard_mismatch;
  double guard_trips = 0, guard_first_time = NaN, guard_first_joint = -1;
  double guard_fallback_time = 0, guard_clock = 0, guard_left = 0, guard_active = 0;
  Estimator(std::int64_t nv, std::int64_t handle);
  std::string check() const override;
  virtual double* xh() = 0;
  virtual int reset(const double* y0, const double* xh0) = 0;
  virtual int advance(const double* y, const double* u, double dt, const double* x_true) = 0;
  // reset, with the guard's record and the output: what a new run or replay starts with
  int restart(const double* y0, const double* xh0);
  // The torque u as the model is told it (friction at the estimate, offset), then advance,
  // then the guard.
  int step(const double* y, const double* u, double dt, const double* x_true);
  const double* out() const { return output.data(); }
  // The observer's log values (r, sigma_hat, kx, ks, Vo term); NaN for the other kinds.
  virtual void observer_log(const double* v, const double* M, double* out5) const;

 private:
  int guard(const double* y, double dt, int code);
};

Estimator* make_estimator(const std::string& kind, std::int64_t nv, std::int64_t handle);
// differentiators.cpp: adaptive_window, holoborodko, savitzky_golay
Estimator* make_differentiator(const std::string& kind, std::int64_t nv);
// kalman_filters.cpp: null_jerk_kalman, disturbance_kalman
Estimator* make_kalman_filter(const std::string& kind, std::int64_t nv, std::int64_t handle);

// ---- sensors ---------------------------------------------------------------------------
// An arm's joint sensors (realism/config.py's SensorSpec). Row r of the random buffers belongs
// to one control tick: standard normals for position and torque noise and the sampling
// instant's jitter, and a uniform deciding stale and dropped samples.
struct Sensor : Component {
  std::int64_t n;
  double quantum = 0, position_noise = 0, torque_noise = 0, timing_jitter = 0;
  double measured = 0, p_drop = 0, p_miss = 0, control_dt = 1e-3;
  Vec scale, bias;
  Vec y, u;
  double last_instant = 0, last_tick = 0;
  double samples = 0, stale = 0, dropped = 0;
  double rows = 0;
  Vec pos_noise, tau_noise, delta, event;
  explicit Sensor(std::int64_t nv);
  const char* type() const override { return "sensor"; }
  void resize_rows(std::int64_t r);
  const double* start(const double* q, const double* v, std::int64_t row);
  double read(double t, const double* q, const double* v, std::int64_t row);  // NaN: dropped
  const double* torque(const double* applied, std::int64_t row);
 private:
  void sample(const double* q, const double* v, double delta, std::int64_t row);
};

// ---- channels --------------------------------------------------------------------------
// One-way link. Ideal (channel.py's DelayChannel): the signal at t - d(t), linearly interpolated,
// the initial value before the first sample. Packet (teleop/channel.py's PacketChannel):
// Gilbert-Elliott loss, per-packet jitter, the receiver holding the newest packet by send time.
struct Channel : Component {
  std::int64_t n;
  bool packet;
  Vec initial;
  double last_delay = 0;
  // ideal: growable ring buffer of (time, value)
  Vec times, values;
  std::int64_t head = 0, count = 0;
  double last_query = -Inf;
  // packet
  double loss = 0, burst = 1, jitter = 0, bad = 0;
  struct Packet { double arrival, sent_at; std::int64_t seq, slot; };
  std::vector<Packet> queue;  // a min-heap on (arrival, sent_at, seq)
  std::vector<std::int64_t> free_slots;
  Vec held;
  double held_sent_at = -Inf, accepted_at = 0;
  std::int64_t seq = 0;
  double sent = 0, lost = 0, reordered = 0, burst_now = 0, bursts = 0, burst_total = 0;
  double age_sum = 0, age_max = 0, queries = 0, hold_max = 0;
  // per control tick: the delay d(t) and the two uniforms of a packet
  double rows = 0;
  Vec delay, loss_u, jitter_u;
  Channel(std::int64_t nv, bool is_packet);
  const char* type() const override { return packet ? "packet_channel" : "delay_channel"; }
  std::string check() const override;
  void resize_rows(std::int64_t r);
  // false: older than every kept sample, or a repeated time (ideal channel)
  bool send(double t, const double* y, double d, double u_loss, double u_jitter);
  // false: t - d went back in time (ideal channel)
  bool receive(double t, double d, double* out);
  // Per send step k (at k dt, with that step's delay and jitter uniform), the first receive
  // step whose reading uses it: the packet's arrival step, or for the ideal channel the first
  // step whose t - d(t) passes (k - 1) dt, where it is interpolated in.
  void needed_steps(std::int64_t k0, std::int64_t steps, double dt, const double* delays,
                    const double* jitter_us, std::int64_t* out) const;
  std::int64_t length() const { return packet ? (std::int64_t)queue.size() : count; }
 private:
  bool lose(double u);
};

// ---- a run -----------------------------------------------------------------------------
enum RunCode : int { RUNNING = 0, ESTIMATOR_FAILED = 1, BLOWN_UP = 2, CHANNEL_BACKWARDS = 3,
                     DONE = 4, NOT_READY = 5 };
enum Interaction : int { NO_INTERACTION = 0, HUMAN = 1, WALL = 2 };
// What went past its limit in a BLOWN_UP run (the status's detail).
enum Blown : int { BLOWN_POSITION = 0, BLOWN_VELOCITY = 1 };
// A live side that lost its peer: P+d toward the position held at the fault instead of the
// remote reading (damping and gravity compensation kept), or no torque.
enum SafeMode : int { SAFE_OFF = 0, SAFE_HOLD = 1, SAFE_ZERO = 2 };

struct Side {
  std::int64_t n = 0;                 // its joints (nv)
  std::int64_t robot = 0, plant = 0;  // Pinocchio handles: the controller's model, the plant
  Estimator* estimator = nullptr;     // null: a Python estimator writes xh_external
  Sensor* sensor = nullptr;
  Friction* friction = nullptr;       // the plant's
  double interaction = NO_INTERACTION, frame = 0;
  Vec point, normal;                  // wall (3 each)
  double stiffness = 0, damping = 0;
  Vec human;                          // rows x substeps x 3 stages x 3: F_h at stage times
  Vec k;                              // damping gains (nv)
  Vec q, v, y, tau, u, u_meas, inter, force, pos, xh_external;
  Vec msg;                            // what it sends its peer: y, or its pose (task coupling)
  Vec limit;                          // actuator limits the plant enforces (empty: none)
  double saturated = 0;               // joints at their limit this control step
  double applied_force[3] = {0, 0, 0};  // task coupling: J^+T (tau - g) at the frame (N)
  double dt_told = 0;
  // the plant's acceleration at the control instant, when the log has computed it already
  Vec a_instant;
  bool a_ready = false;
  const double* xh() { return estimator ? estimator->out() : xh_external.data(); }
};

struct TaskCoupling;

struct Run : Component {
  std::int64_t n;  // the master's nv (the slave's too, but for a task coupling)
  double steps = 0, dt = 1e-3, h = 5e-4, substeps = 2, rk4 = 1, log_every = 1;
  double gravity_compensation = 1, measure_interaction = 1, residual = 0;
  double blowup_position = 1e3, blowup_velocity = 1e3;
  double chunk_start = 0, rows = 0;
  // the log's capacity in rows, 0: the whole run; a caller that streams the log drains it
  // between chunks (and sets logged back to 0)
  double log_rows = 0;
  // Live teleoperation (iiobs/live): -1 both sides here; 0 or 1 only that side, the other a
  // peer process whose readings its channel receives from the network (and whose own
  // channel that peer emulates). safe_mode: a SafeMode.
  double live_side = -1, safe_mode = SAFE_OFF;
  Vec hold;
  Vec p;
  Side side[2];
  Channel* channel[2] = {nullptr, nullptr};  // 0: master -> slave (d_m), 1: slave -> master
  TaskCoupling* coupling = nullptr;          // null: joint-space P+d (Eq. 4)
  // status: code, control step, side, joint, detail (an EstimatorCode or a Blown)
  Vec status;
  Vec log;
  double logged = 0;
  std::int64_t width = 0;
  Run(std::int64_t nv_master, std::int64_t nv_slave);
  const char* type() const override { return "run"; }
  bool in_log(int group) const;  // the log has this LogGroup's columns
  std::string ready() const;  // what is missing before it can run, "" when nothing
  void resize_rows(std::int64_t r);
  void allocate_log();
  // The control step k, in three parts (a Python estimator runs between 1 and 3):
  void sense(std::int64_t k);                 // 1. sensors sample (k > 0)
  void estimate(std::int64_t k, int s);       // 2. a built-in estimator steps
  void act(std::int64_t k);                   // 3. channels, P+d, log row, plants
  void step(std::int64_t k);                  // all of it
  void start();                               // the first readings (k = 0)
  // The times of the human table's entries for control steps k0 <= k < k1, in its order:
  // per step, per plant substep, the integrator's three stage times (0, h/2, h after it).
  void stage_times(std::int64_t k0, std::int64_t k1, double* out) const;
  // Side s's force (3, N) held over every stage of the table's row (an operator's stream).
  void hold_force(int s, std::int64_t row, const double* force);
  bool here(int s) const { return live_side < 0 || (int)live_side == s; }
 private:
  void interact(int s, std::int64_t row, std::int64_t sub, int stage, const double* q,
                const double* v, double* out);
  void accel(int s, std::int64_t row, std::int64_t sub, int stage, const double* q,
             const double* v, double* inter, bool given, double* a);
  void advance(int s, std::int64_t row);
  void log_row(std::int64_t k, double contact);
  bool blown(int s, const Vec& x, double limit, int what, std::int64_t k);
  void saturate(Side& d);
  Vec work, jac, mass, res, total, g, remote, residuals, applied;
};

// The wall's force F (N, world) on a frame at pos moving at vel (world): a spring-damper on
// the depth along normal (into the wall), only in contact and only pushing out.
void wall_force(const double* point, const double* normal, double stiffness, double damping,
                const double* pos, const double* vel, double* F);

// The log's columns, in order: name, width (0: its owner's nv), the group that has it (every
// run, realism, a task coupling, actuator limits), and the side that computes it when the
// sides run apart (live): master, slave, or both, each its own part (summed when the two logs
// are merged, V1 with the coupling spring neither side knows).
enum Owner : int { OWN_MASTER = 0, OWN_SLAVE = 1, OWN_BOTH = 2 };
enum LogGroup : int { GROUP_ALWAYS = 0, GROUP_REALISM = 1, GROUP_TASK = 2, GROUP_LIMITS = 3 };
struct Column { const char* name; int width; int group; int owner; };
extern const Column LOG_COLUMNS[];
extern const int N_LOG_COLUMNS;

// The coupling spring's energy 1/2 (q_m - q_s)^T P (q_m - q_s), P = diag(p): V1's term that
// needs both arms.
double spring_energy(std::int64_t n, const double* p, const double* qm, const double* qs);

// The one log of a run whose sides ran apart, from each side's log (rows x width each, for
// nv_master and nv_slave joints, with the columns of the groups ``groups`` has, a bit per
// LogGroup); V1 gets the joint spring of p, or the task spring of ``coupling``.
void merge_logs(std::int64_t nv_master, std::int64_t nv_slave, int groups, const double* p,
                const TaskCoupling* coupling, const double* master, const double* slave,
                std::int64_t rows, double* out);

// ---- task-space coupling ---------------------------------------------------------------
// The quaternion (x, y, z, w) of a rotation matrix (row-major).
void quaternion_of(const double* R, double* q);

// P+d between the end-effector frames of two arms of any joints (teleop/coupling.py): each side
// sends its frame's pose (position, with the orientation as a quaternion x, y, z, w when it is
// coupled) through its channel, and its torque is
//   tau = J^T (K (x* - x) - D J xh) - k xh + N(-K_n (y - q_rest) - D_n xh) + g(y)
// with x* the other's delayed pose through the registration: the slave's target S R x_m + o,
// the master's R^T (x_s - o) / S (R the rotation from the master's world to the slave's,
// and for orientation R_s* = R R_m A, R_m* = R^T R_s A^T, A aligning the start poses), N the
// null space of the coupled rows of J (through a damped pseudo-inverse), D = zeta K.
struct TaskCoupling : Component {
  std::int64_t n[2];
  double scale = 1, orientation = 0, regularization = 1e-3;
  Vec offset, rotation, align;  // o (3); R and A (9 each, row-major)
  double frame[2] = {0, 0}, kp[2] = {0, 0}, ko[2] = {0, 0}, dp[2] = {0, 0}, dor[2] = {0, 0};
  double weight[2] = {1, 1};    // V1's weights of each side's kinetic energy
  // the largest force (N) a side's actuators exert at its frame (0: none), as a haptic
  // device's driver clamps it: beyond it, the torque less gravity's is scaled down
  double force_limit[2] = {0, 0};
  Vec k[2], null_k[2], null_d[2], q_rest[2];
  // what the last message() and torque() of each side saw (read by the run's log); gram: the
  // Cholesky factor of J J^T + regularization^2 I of the coupled rows, from the last message()
  Vec jac[2], pos[2], rot[2], target[2], force[2], gram[2];
  TaskCoupling(std::int64_t nv_master, std::int64_t nv_slave);
  const char* type() const override { return "task_coupling"; }
  std::string check() const override;
  std::string sizes() const;  // the null-space vectors' sizes, "" when consistent
  std::int64_t width() const { return orientation != 0 ? 7 : 3; }
  std::int64_t rows() const { return orientation != 0 ? 6 : 3; }  // coupled rows of J
  // side s has a posture spring in the null space of its coupled rows
  bool null_space(int s) const { return !null_k[s].empty() && n[s] > rows(); }
  int gram_rows(int s) const { return null_space(s) ? (int)rows() : 3; }  // rows of gram[s]
  // side s's message at coordinates y of its model (handle h)
  void message(int s, std::int64_t h, const double* y, double* out);
  // side s's torque toward ``remote`` (the other's message; ``own``: its own frame's pose,
  // not mapped: a live side holding where it was), g the gravity compensation added
  void torque(int s, std::int64_t h, const double* y, const double* xh, const double* remote,
              bool own, const double* g, double* tau, double* work);
  // the Cartesian force (N, world) the torque ``tau_net`` exerts at side s's frame, by the
  // damped least-squares inverse of the Jacobian of its last message()
  void frame_force(int s, const double* tau_net, double* F) const;
  // scale tau - g down to side s's force limit at its frame; true when it did
  bool limit_force(int s, const double* g, double* tau, double* work) const;
  // V1's coupling spring between the poses (position 3, quaternion 4) of the two frames
  double potential(const double* pos_m, const double* quat_m, const double* pos_s,
                   const double* quat_s) const;
};

}  // namespace iiobs
