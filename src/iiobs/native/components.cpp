// Named parameters and state, friction, joint sensors and channels (see engine.hpp).
#include <algorithm>

#include "engine.hpp"

namespace iiobs {

// ---- Component -------------------------------------------------------------------------
void Component::param(const char* name, double* x) {
  entries.push_back({name, [x] { return x; }, [] { return std::int64_t(1); }, true, 1, nullptr});
}

void Component::param(const char* name, Vec* x, std::int64_t required) {
  entries.push_back({name, [x] { return x->data(); }, [x] { return (std::int64_t)x->size(); },
                     true, required, [x](std::int64_t n) { x->assign(n, 0.0); }});
}

void Component::state(const char* name, double* x) {
  entries.push_back({name, [x] { return x; }, [] { return std::int64_t(1); }, false, 1, nullptr});
}

void Component::state(const char* name, Vec* x) {
  entries.push_back({name, [x] { return x->data(); }, [x] { return (std::int64_t)x->size(); },
                     false, 0, nullptr});
}

void Component::state(const char* name, std::function<double*()> data,
                      std::function<std::int64_t()> size) {
  entries.push_back({name, std::move(data), std::move(size), false, 0, nullptr});
}

int Component::set(const std::string& name, const double* v, std::int64_t n) {
  for (Entry& e : entries) {
    if (e.name != name) continue;
    if (!e.settable) return 3;
    if (e.resize) {
      if (e.required >= 0 && n != e.required) return 2;
      e.resize(n);
    } else if (n != 1) {
      return 2;
    }
    std::copy(v, v + n, e.data());
    return 0;
  }
  return 1;
}

double* Component::view(const std::string& name, std::int64_t* size) {
  for (Entry& e : entries) {
    if (e.name == name) {
      *size = e.size();
      return e.data();
    }
  }
  *size = -1;
  return nullptr;
}

std::string Component::names(bool settable) const {
  std::string out;
  for (const Entry& e : entries) {
    if (e.settable != settable) continue;
    if (!out.empty()) out += ",";
    out += e.name;
  }
  return out;
}

// ---- friction --------------------------------------------------------------------------
Friction::Friction(std::int64_t nv)
    : n(nv), viscous(nv, 0.0), coulomb(nv, 0.0), stiction(nv, 0.0) {
  param("viscous", &viscous, nv);
  param("coulomb", &coulomb, nv);
  param("stiction", &stiction, nv);
  param("stribeck_velocity", &stribeck_velocity);
  param("smoothing_velocity", &smoothing_velocity);
}

void Friction::add_torque(const double* v, double* out) const {
  for (std::int64_t j = 0; j < n; ++j) {
    const double x = v[j] / stribeck_velocity;
    const double level = coulomb[j] + stiction[j] * std::exp(-x * x);
    out[j] -= viscous[j] * v[j] + level * std::tanh(v[j] / smoothing_velocity);
  }
}

// ---- sensors ---------------------------------------------------------------------------
Sensor::Sensor(std::int64_t nv) : n(nv), scale(nv, 1.0), bias(nv, 0.0), y(nv, 0.0), u(nv, 0.0) {
  param("quantum", &quantum);
  param("position_noise", &position_noise);
  param("torque_noise", &torque_noise);
  param("timing_jitter", &timing_jitter);
  param("measured", &measured);
  param("p_drop", &p_drop);
  param("p_miss", &p_miss);
  param("control_dt", &control_dt);
  param("scale", &scale, nv);
  param("bias", &bias, nv);
  state("y", &y);
  state("u", &u);
  state("samples", &samples);
  state("stale", &stale);
  state("dropped", &dropped);
  state("rows", &rows);
  state("pos_noise", &pos_noise);
  state("tau_noise", &tau_noise);
  state("delta", &delta);
  state("event", &event);
}

void Sensor::resize_rows(std::int64_t r) {
  rows = (double)r;
  pos_noise.assign(r * n, 0.0);
  tau_noise.assign(r * n, 0.0);
  delta.assign(r, 0.0);
  event.assign(r, 1.0);
}

void Sensor::sample(const double* q, const double* v, double d, std::int64_t row) {
  const double* noise = pos_noise.data() + row * n;
  for (std::int64_t j = 0; j < n; ++j) {
    double x = v[j] * d + q[j] + position_noise * noise[j];
    if (quantum > 0) x = std::nearbyint(x / quantum) * quantum;
    y[j] = x;
  }
}

const double* Sensor::start(const double* q, const double* v, std::int64_t row) {
  sample(q, v, 0.0, row);
  last_instant = last_tick = 0.0;
  return y.data();
}

double Sensor::read(double t, const double* q, const double* v, std::int64_t row) {
  const double e = event[row];
  if (e < p_drop) {
    dropped += 1;
    return NaN;
  }
  // the sampling instant stays within +-0.45 periods of its tick, so instants keep their order
  const double clip = 0.45 * control_dt;
  const double d = std::min(std::max(timing_jitter * delta[row], -clip), clip);
  samples += 1;
  if (e < p_miss) {
    stale += 1;  // the reading repeats exactly, under a new time stamp
  } else {
    sample(q, v, d, row);
  }
  const double instant = t + d;
  const double told = measured != 0 ? instant - last_instant : t - last_tick;
  last_instant = instant;
  last_tick = t;
  return told;
}

const double* Sensor::torque(const double* applied, std::int64_t row) {
  const double* noise = tau_noise.data() + row * n;
  for (std::int64_t j = 0; j < n; ++j) u[j] = scale[j] * applied[j] + bias[j] + torque_noise * noise[j];
  return u.data();
}

// ---- channels --------------------------------------------------------------------------
Channel::Channel(std::int64_t nv, bool is_packet)
    : n(nv), packet(is_packet), initial(nv, 0.0), held(nv, 0.0) {
  param("initial", &initial, nv);
  param("last_delay", &last_delay);
  state("rows", &rows);
  state("delay", &delay);
  if (packet) {
    param("loss", &loss);
    param("burst", &burst);
    param("jitter", &jitter);
    param("bad", &bad);
    for (auto& [name, x] : std::vector<std::pair<const char*, double*>>{
             {"sent", &sent}, {"lost", &lost}, {"reordered", &reordered},
             {"burst_now", &burst_now}, {"bursts", &bursts}, {"burst_total", &burst_total},
             {"age_sum", &age_sum}, {"age_max", &age_max}, {"queries", &queries},
             {"hold_max", &hold_max}})
      state(name, x);
    state("held", &held);
    state("loss_u", &loss_u);
    state("jitter_u", &jitter_u);
  }
}

std::string Channel::check() const {
  if (packet && !(burst >= 1)) return "burst must be >= 1";
  if (packet && !(loss >= 0 && loss < 1)) return "loss must be in [0, 1)";
  return "";
}

void Channel::resize_rows(std::int64_t r) {
  rows = (double)r;
  delay.assign(r, 0.0);
  if (packet) {
    loss_u.assign(r, 1.0);
    jitter_u.assign(r, 0.0);
  }
}

// Gilbert-Elliott: every packet lost in the bad state, none in the good one; from the loss
// fraction L and mean burst B: P(bad -> good) = 1 / B, P(good -> bad) = L / (1 - L) / B.
// B = 1 is independent loss instead, which the chain cannot express.
bool Channel::lose(double u) {
  if (burst == 1.0) return u < loss;
  if (bad != 0) {
    bad = u < 1.0 / burst ? 0.0 : 1.0;
  } else {
    bad = u < loss / (1.0 - loss) / burst ? 1.0 : 0.0;
  }
  return bad != 0;
}

static bool later(const Channel::Packet& a, const Channel::Packet& b) {
  if (a.arrival != b.arrival) return a.arrival > b.arrival;
  if (a.sent_at != b.sent_at) return a.sent_at > b.sent_at;
  return a.seq > b.seq;
}

// Ideal channel: a sample later than every kept one is appended; an earlier one (a live
// network reorders) is put in time order among them, unless no kept sample is older, when it
// is of no more use (the receiver has moved past it) and refused, as is a repeated time.
bool Channel::send(double t, const double* y, double d, double u_loss, double u_jitter) {
  if (!packet) {
    if (count > 0 && !(t > times[head])) return false;  // (a repeated time: found below)
    if (count == (std::int64_t)times.size()) {  // grow, keeping the order
      const std::int64_t cap = count;
      const std::int64_t grown = std::max<std::int64_t>(16, 2 * cap);
      Vec nt(grown), nv(grown * n);
      for (std::int64_t i = 0; i < count; ++i) {
        const std::int64_t src = (head + i) % cap;
        nt[i] = times[src];
        std::copy(values.begin() + src * n, values.begin() + (src + 1) * n, nv.begin() + i * n);
      }
      times.swap(nt);
      values.swap(nv);
      head = 0;
    }
    const std::int64_t cap = (std::int64_t)times.size();
    auto slot = [&](std::int64_t i) { return (head + i) % cap; };
    std::int64_t at = count;  // where t goes, found from the newest back
    while (at > 0 && times[slot(at - 1)] > t) --at;
    if (at > 0 && times[slot(at - 1)] == t) return false;
    for (std::int64_t i = count; i > at; --i) {
      times[slot(i)] = times[slot(i - 1)];
      std::copy(values.begin() + slot(i - 1) * n, values.begin() + (slot(i - 1) + 1) * n,
                values.begin() + slot(i) * n);
    }
    times[slot(at)] = t;
    std::copy(y, y + n, values.begin() + slot(at) * n);
    ++count;
    return true;
  }
  sent += 1;
  if (lose(u_loss)) {
    lost += 1;
    burst_now += 1;
    return true;
  }
  if (burst_now > 0) {
    bursts += 1;
    burst_total += burst_now;
    burst_now = 0;
  }
  std::int64_t slot;
  if (free_slots.empty()) {
    slot = (std::int64_t)(values.size() / n);
    values.resize(values.size() + n);
  } else {
    slot = free_slots.back();
    free_slots.pop_back();
  }
  std::copy(y, y + n, values.begin() + slot * n);
  queue.push_back({t + d + jitter * u_jitter, t, ++seq, slot});
  std::push_heap(queue.begin(), queue.end(), later);
  return true;
}

bool Channel::receive(double t, double d, double* out) {
  if (packet) {
    while (!queue.empty() && queue.front().arrival <= t) {
      std::pop_heap(queue.begin(), queue.end(), later);
      const Packet p = queue.back();
      queue.pop_back();
      if (p.sent_at > held_sent_at) {
        held_sent_at = p.sent_at;
        accepted_at = t;
        std::copy(values.begin() + p.slot * n, values.begin() + (p.slot + 1) * n, held.begin());
      } else {
        reordered += 1;
      }
      free_slots.push_back(p.slot);
    }
    if (held_sent_at > -Inf) {
      const double age = t - held_sent_at;
      last_delay = age;
      age_sum += age;
      queries += 1;
      age_max = std::max(age_max, age);
      hold_max = std::max(hold_max, t - accepted_at);
      std::copy(held.begin(), held.end(), out);
    } else {
      std::copy(initial.begin(), initial.end(), out);
    }
    return true;
  }
  last_delay = d;
  const double tq = t - d;
  if (tq < last_query - 1e-12) return false;
  last_query = tq;
  const std::int64_t cap = (std::int64_t)times.size();
  while (count >= 2 && times[(head + 1) % cap] <= tq) {
    head = (head + 1) % cap;
    --count;
  }
  if (count == 0 || tq < times[head]) {
    std::copy(initial.begin(), initial.end(), out);
  } else if (count == 1) {
    std::copy(values.begin() + head * n, values.begin() + (head + 1) * n, out);
  } else {
    const std::int64_t next = (head + 1) % cap;
    const double w = (tq - times[head]) / (times[next] - times[head]);
    const double* a = values.data() + head * n;
    const double* b = values.data() + next * n;
    for (std::int64_t j = 0; j < n; ++j) out[j] = a[j] + w * (b[j] - a[j]);
  }
  return true;
}

// Packet: the first step j with j dt >= the arrival (receive takes what has arrived by t).
// Ideal: the first step j >= k whose t - d(t) exceeds (k - 1) dt (t - d never decreases).
void Channel::needed_steps(std::int64_t k0, std::int64_t steps, double dt, const double* delays,
                           const double* jitter_us, std::int64_t* out) const {
  // rows are the send steps k0 <= k < k0 + steps; what a step needs past the last row is
  // not known here (an ideal channel's answer is then k0 + steps)
  if (packet) {
    for (std::int64_t i = 0; i < steps; ++i) {
      const double arrival = (double)(k0 + i) * dt + delays[i] + jitter * jitter_us[i];
      std::int64_t j = (std::int64_t)std::ceil(arrival / dt);
      while (j > 0 && (double)(j - 1) * dt >= arrival) --j;
      while ((double)j * dt < arrival) ++j;
      out[i] = j;
    }
    return;
  }
  const std::int64_t end = k0 + steps;
  std::int64_t j = k0;
  for (std::int64_t k = k0; k < end; ++k) {
    j = std::max(j, k);
    while (j < end && !((double)j * dt - delays[j - k0] > (double)(k - 1) * dt)) ++j;
    out[k - k0] = j;
  }
}

}  // namespace iiobs
