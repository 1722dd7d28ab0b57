// The engine's C ABI, as iiobs/native/lib.py declares it for ctypes.
#include <cstring>

#include "engine.hpp"

namespace iiobs {
bool observer_gains(Estimator* e, double r, double sh, double sigma, double* out2);
bool observer_derivative(Estimator* e, const double* y, const double* u, const double* s,
                         double* out);
double observer_projection(double sh, double theta, double eps);
}  // namespace iiobs

using namespace iiobs;

static std::int64_t copy_out(const std::string& text, char* buf, std::int64_t cap) {
  if (buf != nullptr && cap > 0) {
    const std::size_t k = std::min<std::size_t>(text.size(), (std::size_t)cap - 1);
    std::memcpy(buf, text.data(), k);
    buf[k] = '\0';
  }
  return (std::int64_t)text.size();
}

extern "C" {

// ---- components ------------------------------------------------------------------------
// type: friction, sensor, delay_channel, packet_channel, run, task_coupling, or an estimator
// kind; handle: the model of a model-based estimator, and for a run or a task coupling the
// slave's nv (0: nv, the master's). Null for an unknown type.
Component* iiobs_new(const char* type, std::int64_t nv, std::int64_t handle) {
  const std::string t = type;
  if (t == "friction") return new Friction(nv);
  if (t == "sensor") return new Sensor(nv);
  if (t == "delay_channel") return new Channel(nv, false);
  if (t == "packet_channel") return new Channel(nv, true);
  if (t == "run") return new Run(nv, handle > 0 ? handle : nv);
  if (t == "task_coupling") return new TaskCoupling(nv, handle > 0 ? handle : nv);
  return make_estimator(t, nv, handle);
}

void iiobs_delete(Component* c) { delete c; }

const char* iiobs_type(const Component* c) { return c->type(); }

// 0 set; 1 unknown name; 2 wrong size; 3 not settable; 4 set but inconsistent (iiobs_check)
int iiobs_set(Component* c, const char* name, const double* v, std::int64_t n) {
  const int code = c->set(name, v, n);
  if (code == 0 && !c->check().empty()) return 4;
  return code;
}

double* iiobs_view(Component* c, const char* name, std::int64_t* size) { return c->view(name, size); }

std::int64_t iiobs_names(Component* c, int settable, char* buf, std::int64_t cap) {
  return copy_out(c->names(settable != 0), buf, cap);
}

std::int64_t iiobs_check(Component* c, char* buf, std::int64_t cap) { return copy_out(c->check(), buf, cap); }

// ---- estimators ------------------------------------------------------------------------
int iiobs_estimator_reset(Estimator* e, const double* y0, const double* xh0) {
  return e->restart(y0, xh0);
}

int iiobs_estimator_step(Estimator* e, const double* y, const double* u, double dt,
                         const double* x_true) {
  return e->step(y, u, dt, x_true);
}

void iiobs_estimator_compensate(Estimator* e, const Friction* f) { e->compensation = f; }

void iiobs_estimator_model(Estimator* e, std::int64_t handle) { e->model = handle; }

// The estimates (N x nv) over a recorded trajectory: sample k's y, the torque held from k - 1,
// the interval told at k (NaN: missing, the estimate is held); the rows from a failed step on
// are NaN.
void iiobs_estimator_replay(Estimator* e, std::int64_t N, const double* y, const double* u,
                            const double* dt, double* out) {
  const std::int64_t n = e->n;
  e->restart(y, nullptr);
  std::fill(out, out + N * n, 0.0);
  for (std::int64_t k = 1; k < N; ++k) {
    if (!std::isnan(dt[k]) && e->step(y + k * n, u + (k - 1) * n, dt[k], nullptr) != EST_OK) {
      std::fill(out + k * n, out + N * n, NaN);
      return;
    }
    std::copy(e->out(), e->out() + n, out + k * n);
  }
}

void iiobs_estimator_observer_log(Estimator* e, const double* v, const double* M, double* out5) {
  e->observer_log(v, M, out5);
}

int iiobs_observer_gains(Estimator* e, double r, double sh, double sigma, double* out2) {
  return observer_gains(e, r, sh, sigma, out2) ? 0 : 1;
}

int iiobs_observer_derivative(Estimator* e, const double* y, const double* u, const double* s,
                              double* out) {
  return observer_derivative(e, y, u, s, out) ? 0 : 1;
}

double iiobs_observer_projection(double sh, double theta, double eps) {
  return observer_projection(sh, theta, eps);
}

void iiobs_wall_force(const double* point, const double* normal, double stiffness,
                      double damping, const double* pos, const double* vel, double* F) {
  wall_force(point, normal, stiffness, damping, pos, vel, F);
}

// ---- friction, sensors, channels -------------------------------------------------------
void iiobs_friction_torque(Friction* f, const double* v, double* out) {
  std::fill(out, out + f->n, 0.0);
  f->add_torque(v, out);
}

void iiobs_sensor_rows(Sensor* s, std::int64_t rows) { s->resize_rows(rows); }
void iiobs_sensor_start(Sensor* s, const double* q, const double* v, std::int64_t row) {
  s->start(q, v, row);
}
double iiobs_sensor_read(Sensor* s, double t, const double* q, const double* v, std::int64_t row) {
  return s->read(t, q, v, row);
}
void iiobs_sensor_torque(Sensor* s, const double* u, std::int64_t row) { s->torque(u, row); }

void iiobs_channel_rows(Channel* c, std::int64_t rows) { c->resize_rows(rows); }
int iiobs_channel_send(Channel* c, double t, const double* y, double d, double u_loss,
                       double u_jitter) {
  return c->send(t, y, d, u_loss, u_jitter) ? 0 : 1;
}
int iiobs_channel_receive(Channel* c, double t, double d, double* out) {
  return c->receive(t, d, out) ? 0 : 1;
}
std::int64_t iiobs_channel_length(Channel* c) { return c->length(); }
void iiobs_channel_needed(const Channel* c, std::int64_t k0, std::int64_t steps, double dt,
                          const double* delays, const double* jitter_us, std::int64_t* out) {
  c->needed_steps(k0, steps, dt, delays, jitter_us, out);
}

// ---- runs ------------------------------------------------------------------------------
void iiobs_run_handles(Run* r, int side, std::int64_t robot, std::int64_t plant) {
  r->side[side].robot = robot;
  r->side[side].plant = plant;
}

// slot: estimator_ROLE, sensor_ROLE, friction_ROLE, channel_ROLE (the channel carrying ROLE's
// readings), coupling (a task coupling; none: joint-space P+d). 0 done; 1 unknown slot; 2 not
// a component of that kind.
int iiobs_run_attach(Run* r, const char* slot, Component* c) {
  const std::string s = slot;
  if (s == "coupling") {
    r->coupling = c == nullptr ? nullptr : dynamic_cast<TaskCoupling*>(c);
    return c != nullptr && r->coupling == nullptr ? 2 : 0;
  }
  const std::size_t cut = s.rfind('_');
  if (cut == std::string::npos) return 1;
  const std::string what = s.substr(0, cut), role = s.substr(cut + 1);
  const int i = role == "master" ? 0 : role == "slave" ? 1 : -1;
  if (i < 0) return 1;
  Side& d = r->side[i];
  if (what == "estimator") {
    d.estimator = c == nullptr ? nullptr : dynamic_cast<Estimator*>(c);
    return c != nullptr && d.estimator == nullptr ? 2 : 0;
  }
  if (what == "sensor") {
    d.sensor = c == nullptr ? nullptr : dynamic_cast<Sensor*>(c);
    return c != nullptr && d.sensor == nullptr ? 2 : 0;
  }
  if (what == "friction") {
    d.friction = c == nullptr ? nullptr : dynamic_cast<Friction*>(c);
    return c != nullptr && d.friction == nullptr ? 2 : 0;
  }
  if (what == "channel") {
    r->channel[i] = dynamic_cast<Channel*>(c);
    return r->channel[i] == nullptr ? 2 : 0;
  }
  return 1;
}

// Checks the run and allocates its log; 0, or 1 (iiobs_run_ready says why).
int iiobs_run_prepare(Run* r) {
  if (!r->ready().empty()) return 1;
  r->allocate_log();
  return 0;
}

std::int64_t iiobs_run_ready(Run* r, char* buf, std::int64_t cap) { return copy_out(r->ready(), buf, cap); }

void iiobs_run_rows(Run* r, std::int64_t rows) { r->resize_rows(rows); }
void iiobs_run_start(Run* r) { r->start(); }
void iiobs_run_sense(Run* r, std::int64_t k) { r->sense(k); }
void iiobs_run_estimate(Run* r, std::int64_t k, int side) { r->estimate(k, side); }
void iiobs_run_act(Run* r, std::int64_t k) { r->act(k); }
void iiobs_run_step(Run* r, std::int64_t k) { r->step(k); }
void iiobs_run_stage_times(const Run* r, std::int64_t k0, std::int64_t k1, double* out) {
  r->stage_times(k0, k1, out);
}
void iiobs_run_hold_force(Run* r, int side, std::int64_t row, const double* force) {
  r->hold_force(side, row, force);
}

// The compiled driver: control steps k0 <= k < k1 of each of the K runs still running.
void iiobs_runs_advance(Run** runs, std::int64_t K, std::int64_t k0, std::int64_t k1) {
  for (std::int64_t i = 0; i < K; ++i) {
    Run& r = *runs[i];
    for (std::int64_t k = k0; k < k1 && r.status[0] == RUNNING; ++k) r.step(k);
  }
}

// "name:width:group:owner;..." with width 0 for the owner's nv (group: a LogGroup; owner 0
// master, 1 slave, 2 both)
std::int64_t iiobs_log_columns(char* buf, std::int64_t cap) {
  std::string out;
  for (int c = 0; c < N_LOG_COLUMNS; ++c) {
    const Column& col = LOG_COLUMNS[c];
    out += std::string(col.name) + ":" + std::to_string(col.width) + ":" +
           std::to_string(col.group) + ":" + std::to_string(col.owner) + ";";
  }
  return copy_out(out, buf, cap);
}

// groups: a bit per LogGroup the logs have; p: the joint spring, or coupling: a task one's
void iiobs_log_merge(std::int64_t nv_master, std::int64_t nv_slave, int groups, const double* p,
                     const TaskCoupling* coupling, const double* master, const double* slave,
                     std::int64_t rows, double* out) {
  merge_logs(nv_master, nv_slave, groups, p, coupling, master, slave, rows, out);
}

// The codes Python reads: "group:NAME=value,...;..." (run status, estimator step, interaction,
// what blew up, a live side's safe state).
std::int64_t iiobs_codes(char* buf, std::int64_t cap) {
  const std::string out =
      "run:RUNNING=" + std::to_string(RUNNING) + ",ESTIMATOR_FAILED=" +
      std::to_string(ESTIMATOR_FAILED) + ",BLOWN_UP=" + std::to_string(BLOWN_UP) +
      ",CHANNEL_BACKWARDS=" + std::to_string(CHANNEL_BACKWARDS) + ",DONE=" +
      std::to_string(DONE) + ",NOT_READY=" + std::to_string(NOT_READY) +
      ";estimator:OK=" + std::to_string(EST_OK) + ",INPUT_NOT_FINITE=" +
      std::to_string(EST_INPUT_NOT_FINITE) + ",MODEL_NOT_FINITE=" +
      std::to_string(EST_MODEL_NOT_FINITE) + ",OVERFLOW=" + std::to_string(EST_OVERFLOW) +
      ",BAD_DT=" + std::to_string(EST_BAD_DT) + ",NEEDS_TRUTH=" + std::to_string(EST_NEEDS_TRUTH) +
      ";interaction:NONE=" + std::to_string(NO_INTERACTION) + ",HUMAN=" + std::to_string(HUMAN) +
      ",WALL=" + std::to_string(WALL) + ";blown:POSITION=" + std::to_string(BLOWN_POSITION) +
      ",VELOCITY=" + std::to_string(BLOWN_VELOCITY) + ";safe:OFF=" + std::to_string(SAFE_OFF) +
      ",HOLD=" + std::to_string(SAFE_HOLD) + ",ZERO=" + std::to_string(SAFE_ZERO);
  return copy_out(out, buf, cap);
}

}  // extern "C"
