// The physical world of a mission in Enki: bodies, the robot's behaviours (wheel speeds from
// sensors), the enemy's controller, and the continuous processes (battery, gripper, supply,
// fight).
#include "musel/robot/enki/world.hpp"

#include <enki/PhysicalEngine.h>
#include <enki/robots/DifferentialWheeled.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <numbers>
#include <queue>
#include <random>
#include <vector>

#include "musel/error.hpp"
#include "musel/robot/sim/simulator.hpp"
#include "util/random.hpp"

namespace musel {

std::string to_string(arena_behaviour b) {
  switch (b) {
    case arena_behaviour::wait:
      return "wait";
    case arena_behaviour::search:
      return "search";
    case arena_behaviour::avoid:
      return "avoid";
    case arena_behaviour::approach:
      return "approach";
    case arena_behaviour::fight:
      return "fight";
    case arena_behaviour::go_home:
      return "go_home";
  }
  return "?";
}

std::string to_string(arena_object o) {
  switch (o) {
    case arena_object::blue:
      return "blue";
    case arena_object::pink:
      return "pink";
    case arena_object::enemy:
      return "enemy";
  }
  return "?";
}

namespace {

constexpr double pi = std::numbers::pi;
constexpr double inf = std::numeric_limits<double>::infinity();

double wrap(double a) {
  while (a > pi) a -= 2 * pi;
  while (a < -pi) a += 2 * pi;
  return a;
}

// A body of the Enki world. Every body (robot, enemy, units, obstacles) is of this one type
// so that they can live in one array: Enki keeps its objects in a std::set ordered by address
// and resolves collisions in that order, so one array makes the order the construction order
// in every run and on every thread.
class body final : public Enki::DifferentialWheeled {
 public:
  body() : Enki::DifferentialWheeled(1.0, 0.0, 0.0) {}

  void make_driven(double wheel_base, double max_speed) {
    distBetweenWheels = wheel_base;
    maxSpeed = max_speed;
    driven_ = true;
  }
  double max_speed() const { return maxSpeed; }
  double clamp_speed(double v) const { return std::clamp(v, -maxSpeed, maxSpeed); }

 protected:
  // Not DifferentialWheeled::controlStep: it draws motor noise from the process-wide
  // Enki::random even when the noise is 0 (a data race between threads). Noise, where wanted,
  // comes from the mission's own streams.
  void controlStep(double dt) override { Enki::PhysicalObject::controlStep(dt); }

  // The wheels do not slip (as in Enki's DifferentialWheeled), with the current wheel speeds,
  // so that a command takes effect in the step it is given.
  void applyForces(double dt) override {
    if (!driven_) {
      speed = Enki::Vector(0.0, 0.0);
      angSpeed = 0.0;
      return;
    }
    const double l = clamp_speed(leftSpeed), r = clamp_speed(rightSpeed);
    const double v = 0.5 * (l + r);
    const double w = (r - l) / distBetweenWheels;
    speed = Enki::Vector(v * std::cos(angle + w * dt * 0.5), v * std::sin(angle + w * dt * 0.5));
    angSpeed = w;
  }

 private:
  bool driven_ = false;
};

// Guards the construction of Enki bodies: PhysicalObject's constructor increments a
// process-wide id counter without synchronisation.
std::mutex& enki_construction_mutex() {
  static std::mutex m;
  return m;
}

enum body_index : std::size_t { b_robot, b_enemy, b_blue, b_pink, b_obstacles };

// Independent random streams of one mission (the DCM's decisions use stream 6, see
// runner.cpp): a world seen by two supervisors differs only as far as their choices allow.
enum world_stream : std::uint64_t {
  s_search = 1,
  s_supply = 2,
  s_fight = 3,
  s_gripper = 4,
  s_enemy = 5,
  s_sensors = 7
};

struct circle {
  vec2 c;
  double r;
};

// Ray from o in direction (dx, dy) (unit): the smallest t >= 0 where it enters the circle.
double ray_circle(vec2 o, double dx, double dy, const circle& k) {
  const double fx = o.x - k.c.x, fy = o.y - k.c.y;
  const double b = fx * dx + fy * dy;
  const double c = fx * fx + fy * fy - k.r * k.r;
  if (c <= 0.0) return 0.0;
  const double disc = b * b - c;
  if (disc < 0.0 || b > 0.0) return inf;
  return -b - std::sqrt(disc);
}

// Ray against a box (slab test in the box's frame): the entry t, 0 when inside, inf if none.
double ray_box(vec2 o, double dx, double dy, const arena_box& b) {
  const double c = std::cos(b.angle), s = std::sin(b.angle);
  const double px = c * (o.x - b.center.x) + s * (o.y - b.center.y);
  const double py = -s * (o.x - b.center.x) + c * (o.y - b.center.y);
  const double ux = c * dx + s * dy, uy = -s * dx + c * dy;
  double t0 = 0.0, t1 = inf;
  const double lo[2] = {-b.width / 2, -b.height / 2}, hi[2] = {b.width / 2, b.height / 2};
  const double p[2] = {px, py}, u[2] = {ux, uy};
  for (int k = 0; k < 2; ++k) {
    if (std::abs(u[k]) < 1e-12) {
      if (p[k] < lo[k] || p[k] > hi[k]) return inf;
      continue;
    }
    double a = (lo[k] - p[k]) / u[k], z = (hi[k] - p[k]) / u[k];
    if (a > z) std::swap(a, z);
    t0 = std::max(t0, a);
    t1 = std::min(t1, z);
    if (t0 > t1) return inf;
  }
  return t0;
}

}  // namespace

// The grid of shortest distances to the base.
class arena_map {
 public:
  explicit arena_map(const arena_scenario& s) : cell_(10.0) {
    nx_ = std::max(1, static_cast<int>(std::ceil(s.width / cell_)));
    ny_ = std::max(1, static_cast<int>(std::ceil(s.height / cell_)));
    dist_.assign(static_cast<std::size_t>(nx_) * ny_, inf);
    std::vector<unsigned char> blocked(dist_.size(), 0);
    const double grow = s.robot.radius + 4.0;
    for (int j = 0; j < ny_; ++j) {
      for (int i = 0; i < nx_; ++i) {
        const vec2 p = center(i, j);
        bool b = p.x < grow - 2.0 || p.y < grow - 2.0 || p.x > s.width - grow + 2.0 ||
                 p.y > s.height - grow + 2.0;
        for (const arena_box& o : s.obstacles) b = b || distance_to_box(o, p) < grow;
        for (const arena_unit* u : {&s.blue, &s.pink})
          b = b || std::hypot(p.x - u->position.x, p.y - u->position.y) < u->radius + grow;
        blocked[index(i, j)] = b ? 1 : 0;
      }
    }
    // Dijkstra from the free cells near the base centre.
    using item = std::pair<double, std::size_t>;
    std::priority_queue<item, std::vector<item>, std::greater<>> queue;
    for (int j = 0; j < ny_; ++j) {
      for (int i = 0; i < nx_; ++i) {
        const vec2 p = center(i, j);
        const double d = std::hypot(p.x - s.base.x, p.y - s.base.y);
        if (!blocked[index(i, j)] && d <= std::max(cell_, 0.5 * s.base_radius)) {
          dist_[index(i, j)] = d;
          queue.push({d, index(i, j)});
        }
      }
    }
    while (!queue.empty()) {
      const auto [d, k] = queue.top();
      queue.pop();
      if (d > dist_[k]) continue;
      const int i = static_cast<int>(k % nx_), j = static_cast<int>(k / nx_);
      for (int dj = -1; dj <= 1; ++dj) {
        for (int di = -1; di <= 1; ++di) {
          if (!di && !dj) continue;
          const int a = i + di, b = j + dj;
          if (a < 0 || b < 0 || a >= nx_ || b >= ny_ || blocked[index(a, b)]) continue;
          // No cutting corners between two blocked cells.
          if (di && dj && (blocked[index(i + di, j)] || blocked[index(i, j + dj)])) continue;
          const double nd = d + cell_ * (di && dj ? std::numbers::sqrt2 : 1.0);
          if (nd < dist_[index(a, b)]) {
            dist_[index(a, b)] = nd;
            queue.push({nd, index(a, b)});
          }
        }
      }
    }
    base_ = s.base;
  }

  // Where to head from p: `lookahead` cells down the distance field.
  vec2 waypoint(vec2 p, int lookahead) const {
    int i = std::clamp(static_cast<int>(p.x / cell_), 0, nx_ - 1);
    int j = std::clamp(static_cast<int>(p.y / cell_), 0, ny_ - 1);
    if (!std::isfinite(dist_[index(i, j)])) {
      // Pushed into a grown obstacle: the nearest reachable cell.
      double best = inf;
      int bi = -1, bj = -1;
      for (int r = 1; r <= 6 && bi < 0; ++r) {
        for (int b = j - r; b <= j + r; ++b) {
          for (int a = i - r; a <= i + r; ++a) {
            if (a < 0 || b < 0 || a >= nx_ || b >= ny_) continue;
            const double d = dist_[index(a, b)];
            if (std::isfinite(d) && d + cell_ * std::hypot(a - i, b - j) < best) {
              best = d + cell_ * std::hypot(a - i, b - j);
              bi = a;
              bj = b;
            }
          }
        }
      }
      if (bi < 0) return base_;
      return center(bi, bj);
    }
    for (int step = 0; step < lookahead; ++step) {
      double best = dist_[index(i, j)];
      int bi = i, bj = j;
      for (int dj = -1; dj <= 1; ++dj) {
        for (int di = -1; di <= 1; ++di) {
          const int a = i + di, b = j + dj;
          if (a < 0 || b < 0 || a >= nx_ || b >= ny_) continue;
          if (dist_[index(a, b)] < best) {
            best = dist_[index(a, b)];
            bi = a;
            bj = b;
          }
        }
      }
      if (bi == i && bj == j) return base_;  // at the bottom: the base
      i = bi;
      j = bj;
    }
    return center(i, j);
  }

 private:
  std::size_t index(int i, int j) const {
    return static_cast<std::size_t>(j) * static_cast<std::size_t>(nx_) +
           static_cast<std::size_t>(i);
  }
  vec2 center(int i, int j) const { return {(i + 0.5) * cell_, (j + 0.5) * cell_}; }

  double cell_;
  int nx_ = 0, ny_ = 0;
  std::vector<double> dist_;
  vec2 base_;
};

std::shared_ptr<const arena_map> make_arena_map(const arena_scenario& s) {
  validate(s);
  return std::make_shared<const arena_map>(s);
}

struct arena_world::impl {
  const arena_scenario& s;
  std::shared_ptr<const arena_map> map;
  std::size_t n_bodies;
  std::unique_ptr<body[]> bodies;
  Enki::World world;

  std::mt19937_64 g_search, g_supply, g_fight, g_gripper, g_enemy, g_sensors;

  arena_behaviour behaviour = arena_behaviour::wait;
  arena_object target = arena_object::blue;
  activity act = activity::waiting;
  double t = 0.0;
  std::size_t steps = 0;
  double odometry = 0.0;
  double battery = 1.0;
  bool gripper_ok = true;
  double away_time = 0.0;
  double fault_at = inf;

  // Sensing, as of the last step.
  std::vector<double> ranges;
  std::vector<std::size_t> range_hit;  // body index of what each ray hit (n_bodies: walls/none)
  bool seen[num_arena_objects] = {false, false, false};
  double gaps[num_arena_objects] = {inf, inf, inf};
  std::vector<double> enemy_ranges;

  // Search: the heading it steers to, changed at random times.
  double search_heading = 0.0;
  vec2 search_goal;
  bool escaping = false;
  double next_turn = 0.0;

  // Supply.
  bool supply_active = false;
  double supply_contact = 0.0;
  double supply_approach = 0.0;
  double supply_fail_at = inf;
  bool supply_done = false, supply_fail = false;

  // Fight.
  double robot_health = 1.0, enemy_health = 1.0;
  bool enemy_defeated = false;

  // Enemy controller.
  vec2 enemy_goal;
  double enemy_goal_until = 0.0;

  impl(const arena_scenario& sc, std::uint64_t seed, std::size_t mission,
       std::shared_ptr<const arena_map> m)
      : s(sc),
        map(m ? std::move(m) : make_arena_map(sc)),
        n_bodies(b_obstacles + sc.obstacles.size()),
        world(sc.width, sc.height, Enki::Color(0.6, 0.6, 0.6)),
        g_search(stream_seed(seed, mission, s_search)),
        g_supply(stream_seed(seed, mission, s_supply)),
        g_fight(stream_seed(seed, mission, s_fight)),
        g_gripper(stream_seed(seed, mission, s_gripper)),
        g_enemy(stream_seed(seed, mission, s_enemy)),
        g_sensors(stream_seed(seed, mission, s_sensors)) {
    {
      std::lock_guard<std::mutex> lock(enki_construction_mutex());
      bodies = std::make_unique<body[]>(n_bodies);
    }
    world.takeObjectOwnership = false;  // the array owns the bodies

    body& robot = bodies[b_robot];
    robot.setCylindric(s.robot.radius, 20.0, 10.0);
    robot.make_driven(s.robot.wheel_base, s.robot.max_speed);
    robot.setColor(Enki::Color(0.2, 0.2, 0.2));
    robot.pos = Enki::Point(s.base.x, s.base.y);
    robot.angle = 0.0;

    body& enemy = bodies[b_enemy];
    enemy.setCylindric(s.enemy.radius, 20.0, 10.0);
    enemy.make_driven(s.robot.wheel_base * s.enemy.radius / s.robot.radius, s.enemy.max_speed);
    enemy.setColor(Enki::Color(s.enemy.colour.r, s.enemy.colour.g, s.enemy.colour.b));
    enemy.pos = Enki::Point(s.enemy.post.x, s.enemy.post.y);
    enemy.angle = pi;

    const arena_unit* units[2] = {&s.blue, &s.pink};
    for (std::size_t k = 0; k < 2; ++k) {
      body& u = bodies[b_blue + k];
      u.setCylindric(units[k]->radius, 30.0, -1.0);
      u.setColor(Enki::Color(units[k]->colour.r, units[k]->colour.g, units[k]->colour.b));
      u.pos = Enki::Point(units[k]->position.x, units[k]->position.y);
    }
    for (std::size_t k = 0; k < s.obstacles.size(); ++k) {
      const arena_box& o = s.obstacles[k];
      body& b = bodies[b_obstacles + k];
      b.pos = Enki::Point(0.0, 0.0);
      b.setRectangular(o.width, o.height, 40.0, -1.0);
      // setRectangular moves the shape so that its numerically computed centre of mass is
      // at the origin and records the shift in pos; compensate so that the box is exactly
      // where the scenario puts it.
      const Enki::Vector shift = b.pos;
      const double c = std::cos(o.angle), sn = std::sin(o.angle);
      b.pos = Enki::Point(o.center.x + c * shift.x - sn * shift.y,
                          o.center.y + sn * shift.x + c * shift.y);
      b.angle = o.angle;
      b.setColor(Enki::Color(0.45, 0.45, 0.45));
    }
    for (std::size_t k = 0; k < n_bodies; ++k) world.addObject(&bodies[k]);

    ranges.assign(s.robot.sensor_angles.size(), s.robot.sensor_range);
    range_hit.assign(s.robot.sensor_angles.size(), n_bodies);
    enemy_ranges.assign(s.robot.sensor_angles.size(), s.robot.sensor_range);
    fault_at = detail::exponential_always_drawn(g_gripper, s.gripper_fault_rate);
    search_goal = {s.width * detail::uniform01(g_search), s.height * detail::uniform01(g_search)};
    next_turn = detail::exponential_always_drawn(g_search, 1.0 / s.robot.turn_interval);
    enemy_goal = s.enemy.post;
    sense();
  }

  ~impl() {
    // Detach before the bodies go: Enki's World does not own them.
    world.objects.clear();
  }

  vec2 position(std::size_t k) const { return {bodies[k].pos.x, bodies[k].pos.y}; }
  double radius(std::size_t k) const { return bodies[k].getRadius(); }
  bool circular(std::size_t k) const { return k < b_obstacles; }

  // The nearest hit along a ray from `o` (the centre of body `self`), up to max_t; `hit` gets
  // the body index (n_bodies for the outer walls or nothing).
  double cast(std::size_t self, vec2 o, double dir, double max_t, std::size_t& hit) const {
    const double dx = std::cos(dir), dy = std::sin(dir);
    double best = max_t;
    hit = n_bodies;
    // Outer walls.
    if (dx > 1e-12) best = std::min(best, (s.width - o.x) / dx);
    if (dx < -1e-12) best = std::min(best, -o.x / dx);
    if (dy > 1e-12) best = std::min(best, (s.height - o.y) / dy);
    if (dy < -1e-12) best = std::min(best, -o.y / dy);
    for (std::size_t k = 0; k < b_obstacles; ++k) {
      if (k == self) continue;
      const double t = ray_circle(o, dx, dy, {position(k), radius(k)});
      if (t < best) {
        best = t;
        hit = k;
      }
    }
    for (std::size_t k = 0; k < s.obstacles.size(); ++k) {
      const double t = ray_box(o, dx, dy, s.obstacles[k]);
      if (t < best) {
        best = t;
        hit = b_obstacles + k;
      }
    }
    return std::max(0.0, best);
  }

  // No obstacle box on the segment a-b.
  bool line_of_sight(vec2 a, vec2 b) const {
    const double len = std::hypot(b.x - a.x, b.y - a.y);
    if (len < 1e-9) return true;
    const double dx = (b.x - a.x) / len, dy = (b.y - a.y) / len;
    for (const arena_box& o : s.obstacles)
      if (ray_box(a, dx, dy, o) < len) return false;
    return true;
  }

  double gap_between(std::size_t a, std::size_t b) const {
    const vec2 p = position(a), q = position(b);
    return std::hypot(p.x - q.x, p.y - q.y) - radius(a) - radius(b);
  }

  void sense() {
    const vec2 o = position(b_robot);
    const double r = s.robot.radius, range = s.robot.sensor_range;
    for (std::size_t i = 0; i < ranges.size(); ++i) {
      std::size_t hit = n_bodies;
      const double d =
          cast(b_robot, o, bodies[b_robot].angle + s.robot.sensor_angles[i], r + range, hit) - r;
      // Noise is drawn for every ray at every step, whatever it sees, so that the sensor
      // stream stays aligned between runs that differ elsewhere.
      const double noisy = d + s.robot.sensor_noise * detail::standard_normal(g_sensors);
      ranges[i] = std::clamp(noisy, 0.0, range);
      range_hit[i] = d < range ? hit : n_bodies;
    }
    for (std::size_t k = 0; k < num_arena_objects; ++k) {
      const std::size_t b = k == 2 ? b_enemy : b_blue + k;
      gaps[k] = gap_between(b_robot, b);
      seen[k] = gaps[k] <= s.robot.detector_range && line_of_sight(o, position(b)) &&
                !(b == b_enemy && enemy_defeated);
    }
    const vec2 e = position(b_enemy);
    const double er = s.enemy.radius;
    for (std::size_t i = 0; i < enemy_ranges.size(); ++i) {
      std::size_t hit = n_bodies;
      enemy_ranges[i] =
          cast(b_enemy, e, bodies[b_enemy].angle + s.robot.sensor_angles[i], er + range, hit) - er;
    }
  }

  // Obstacle avoidance on distance readings: a turn rate away from what is near, and how
  // blocked the way ahead is (0 free, 1 touching). Rays that hit `ignore` do not count.
  void avoidance(const std::vector<double>& rd, const std::vector<std::size_t>* hits,
                 std::size_t ignore, double& turn, double& blocked) const {
    turn = 0.0;
    blocked = 0.0;
    const double range = s.robot.sensor_range;
    double left = 0.0, right = 0.0;
    for (std::size_t i = 0; i < rd.size(); ++i) {
      if (hits && (*hits)[i] == ignore) continue;
      const double a = s.robot.sensor_angles[i];
      const double p = std::max(0.0, 1.0 - rd[i] / range);
      const double front = std::max(0.0, std::cos(a));
      blocked = std::max(blocked, p * front * front);
      if (a > 1e-9) left += p * (0.5 + 0.5 * front);
      if (a < -1e-9) right += p * (0.5 + 0.5 * front);
      if (std::abs(a) <= 1e-9) {
        // Straight ahead: turn to the freer side (decided below).
        left += 0.5 * p;
        right += 0.5 * p;
      }
    }
    turn = 2.5 * (right - left);
    if (blocked > 0.5 && std::abs(right - left) < 0.05) turn = 2.5;  // a dead end: turn left
  }

  // Wheel speeds for a forward speed v (cm/s) and turn rate w (rad/s), scaled into range.
  static void drive(body& b, double v, double w, double wheel_base) {
    double l = v - 0.5 * w * wheel_base, r = v + 0.5 * w * wheel_base;
    const double m = std::max(std::abs(l), std::abs(r));
    if (m > b.max_speed() && m > 0.0) {
      l *= b.max_speed() / m;
      r *= b.max_speed() / m;
    }
    b.leftSpeed = l;
    b.rightSpeed = r;
  }

  // Steering toward `heading` with avoidance; `speed` the wanted forward speed.
  void steer(body& b, double own_angle, double heading, double speed, double turn, double blocked,
             double wheel_base) const {
    const double err = wrap(heading - own_angle);
    const double w = 2.5 * err * (1.0 - 0.7 * std::min(1.0, blocked * 1.5)) + turn;
    const double v =
        speed * std::max(0.0, std::cos(err)) * std::clamp(1.2 - 1.5 * blocked, 0.0, 1.0);
    drive(b, v, w, wheel_base);
  }

  double bearing(std::size_t from, std::size_t to) const {
    const vec2 p = position(from), q = position(to);
    return std::atan2(q.y - p.y, q.x - p.x);
  }

  void control_robot() {
    body& rb = bodies[b_robot];
    const double vmax = s.robot.max_speed, wb = s.robot.wheel_base;
    double turn = 0.0, blocked = 0.0;
    switch (behaviour) {
      case arena_behaviour::wait:
        rb.leftSpeed = rb.rightSpeed = 0.0;
        break;
      case arena_behaviour::search: {
        // Random turns toward random points of the arena: unlike turns by a random angle
        // (a random walk, which stays near where it started) they carry the robot into
        // every bay.
        if (t >= next_turn) {
          search_goal = {s.width * detail::uniform01(g_search),
                         s.height * detail::uniform01(g_search)};
          next_turn = t + detail::exponential_always_drawn(g_search, 1.0 / s.robot.turn_interval);
        }
        const vec2 p = position(b_robot);
        search_heading = std::atan2(search_goal.y - p.y, search_goal.x - p.x);
        avoidance(ranges, nullptr, n_bodies, turn, blocked);
        if (blocked > 0.6) {
          // Against an obstacle the goal gives way: turn in place until the way is free,
          // then head for a new random point (a goal behind a wall would hold the robot
          // in the balance of goal and avoidance).
          drive(rb, 0.0, turn >= 0.0 ? 2.0 : -2.0, wb);
          if (!escaping) {
            search_goal = {s.width * detail::uniform01(g_search),
                           s.height * detail::uniform01(g_search)};
            escaping = true;
          }
        } else {
          escaping = false;
          steer(rb, rb.angle, search_heading, vmax, turn, blocked, wb);
        }
        break;
      }
      case arena_behaviour::avoid: {
        avoidance(ranges, nullptr, n_bodies, turn, blocked);
        const double away = wrap(bearing(b_enemy, b_robot));
        search_heading = away;
        steer(rb, rb.angle, away, vmax, turn, blocked, wb);
        break;
      }
      case arena_behaviour::approach: {
        const std::size_t tb = target == arena_object::pink ? b_pink : b_blue;
        avoidance(ranges, &range_hit, tb, turn, blocked);
        const double g = gap_between(b_robot, tb);
        const double heading = bearing(b_robot, tb);
        if (g <= 0.5 * s.supply.contact) {
          // In contact: hold still facing the unit.
          drive(rb, 0.0, 2.0 * wrap(heading - rb.angle), wb);
        } else {
          const double v = std::min(vmax, 0.3 * vmax + 1.5 * g);
          steer(rb, rb.angle, heading, v, turn, blocked, wb);
        }
        break;
      }
      case arena_behaviour::fight: {
        avoidance(ranges, &range_hit, b_enemy, turn, blocked);
        steer(rb, rb.angle, bearing(b_robot, b_enemy), vmax, turn, blocked, wb);
        break;
      }
      case arena_behaviour::go_home: {
        avoidance(ranges, nullptr, n_bodies, turn, blocked);
        const vec2 p = position(b_robot);
        const vec2 w = map->waypoint(p, 5);
        const double heading = std::atan2(w.y - p.y, w.x - p.x);
        // The map knows the static obstacles; the sensors matter for what moves (the enemy)
        // and for corners the grid rounds.
        steer(rb, rb.angle, heading, vmax, 0.5 * turn, 0.5 * blocked, wb);
        break;
      }
    }
  }

  void control_enemy() {
    body& eb = bodies[b_enemy];
    const double wb = s.robot.wheel_base * s.enemy.radius / s.robot.radius;
    if (enemy_defeated) {
      eb.leftSpeed = eb.rightSpeed = 0.0;
      return;
    }
    const vec2 e = position(b_enemy), r = position(b_robot);
    const double gap = gap_between(b_enemy, b_robot);
    const bool sees_robot = gap <= s.enemy.sight_range && line_of_sight(e, r);
    const bool near_post = std::hypot(r.x - s.enemy.post.x, r.y - s.enemy.post.y) <= s.enemy.leash;
    double turn = 0.0, blocked = 0.0;
    if (behaviour == arena_behaviour::fight || (sees_robot && near_post)) {
      // Ram (in a fight) or pursue: straight at the robot, avoiding only the rest.
      avoidance(enemy_ranges, nullptr, n_bodies, turn, blocked);
      const double to_robot = std::atan2(r.y - e.y, r.x - e.x);
      const double push = behaviour == arena_behaviour::fight ? 1.0 : 0.9;
      steer(eb, eb.angle, to_robot, push * s.enemy.max_speed, gap < 20.0 ? 0.0 : 0.5 * turn,
            gap < 20.0 ? 0.0 : blocked, wb);
      return;
    }
    // Wander between random points near the post.
    if (t >= enemy_goal_until || std::hypot(enemy_goal.x - e.x, enemy_goal.y - e.y) < 15.0) {
      enemy_goal = s.enemy.post;
      for (int k = 0; k < 8; ++k) {
        const double a = 2 * pi * detail::uniform01(g_enemy);
        const double d = s.enemy.wander_radius * std::sqrt(detail::uniform01(g_enemy));
        const vec2 g{s.enemy.post.x + d * std::cos(a), s.enemy.post.y + d * std::sin(a)};
        bool free = g.x > s.enemy.radius && g.y > s.enemy.radius &&
                    g.x < s.width - s.enemy.radius && g.y < s.height - s.enemy.radius;
        for (const arena_box& o : s.obstacles)
          free = free && distance_to_box(o, g) > s.enemy.radius;
        if (free) {
          enemy_goal = g;
          break;
        }
      }
      enemy_goal_until = t + 4.0 + 8.0 * detail::uniform01(g_enemy);
    }
    avoidance(enemy_ranges, nullptr, n_bodies, turn, blocked);
    steer(eb, eb.angle, std::atan2(enemy_goal.y - e.y, enemy_goal.x - e.x), 0.6 * s.enemy.max_speed,
          turn, blocked, wb);
  }

  void step() {
    const double dt = s.control_period();
    control_robot();
    control_enemy();
    body& rb = bodies[b_robot];
    const double travel =
        0.5 * (std::abs(rb.clamp_speed(rb.leftSpeed)) + std::abs(rb.clamp_speed(rb.rightSpeed))) *
        dt;
    world.step(dt, s.physics_oversampling);
    t += dt;
    ++steps;
    odometry += travel;

    battery -= s.battery.per_cm * travel + s.battery.per_second[static_cast<std::size_t>(act)] * dt;
    battery = std::max(0.0, battery);

    const bool home = at_base();
    if (!home) away_time += dt;
    if (gripper_ok && away_time >= fault_at) gripper_ok = false;

    sense();

    if (behaviour == arena_behaviour::approach && supply_active && !supply_done && !supply_fail) {
      const std::size_t tb = target == arena_object::pink ? b_pink : b_blue;
      const double supply_time =
          target == arena_object::pink ? s.pink.supply_time : s.blue.supply_time;
      supply_approach += dt;
      if (gap_between(b_robot, tb) <= s.supply.contact) {
        if (!gripper_ok) {
          supply_fail = true;  // a faulty gripper cannot hold the supply
        } else {
          supply_contact += dt;
          if (supply_contact >= supply_fail_at) {
            supply_fail = true;
          } else if (supply_contact >= supply_time - 1e-9) {
            supply_done = true;
          }
        }
      } else if (supply_contact == 0.0 && supply_approach >= s.supply.approach_timeout) {
        supply_fail = true;
      }
    }

    if (behaviour == arena_behaviour::fight && !enemy_defeated) {
      // Two draws per step, in contact or not, keep the fight stream aligned.
      const double u_robot = detail::uniform01(g_fight), u_enemy = detail::uniform01(g_fight);
      if (gap_between(b_robot, b_enemy) <= s.fight.contact) {
        const double robot_rate =
            s.fight.robot_hits_empty +
            (s.fight.robot_hits_full - s.fight.robot_hits_empty) * std::clamp(battery, 0.0, 1.0);
        if (u_robot < -std::expm1(-robot_rate * dt)) enemy_health -= s.fight.robot_damage;
        if (enemy_health <= 1e-9) {
          enemy_health = 0.0;
          enemy_defeated = true;
        } else if (u_enemy < -std::expm1(-s.fight.enemy_hits * dt)) {
          robot_health = std::max(0.0, robot_health - s.fight.enemy_damage);
          if (robot_health <= 1e-9) robot_health = 0.0;
        }
      }
    }
    if (enemy_defeated) {
      bodies[b_enemy].setColor(Enki::Color(0.35, 0.35, 0.35));
      seen[2] = false;
    }
  }

  bool at_base() const {
    const vec2 p = position(b_robot);
    return std::hypot(p.x - s.base.x, p.y - s.base.y) <= s.base_radius;
  }
};

arena_world::arena_world(const arena_scenario& s, std::uint64_t seed, std::size_t mission,
                         std::shared_ptr<const arena_map> map) {
  validate(s);
  impl_ = std::make_unique<impl>(s, seed, mission, std::move(map));
}

arena_world::~arena_world() = default;

const arena_scenario& arena_world::scenario() const noexcept {
  return impl_->s;
}

void arena_world::set_behaviour(arena_behaviour b, arena_object target) {
  impl_->behaviour = b;
  impl_->target = target;
}

arena_behaviour arena_world::behaviour() const noexcept {
  return impl_->behaviour;
}
arena_object arena_world::target() const noexcept {
  return impl_->target;
}
void arena_world::set_activity(activity a) noexcept {
  impl_->act = a;
}
void arena_world::step() {
  impl_->step();
}
double arena_world::time() const noexcept {
  return impl_->t;
}
std::size_t arena_world::steps() const noexcept {
  return impl_->steps;
}

pose arena_world::robot() const noexcept {
  const body& b = impl_->bodies[b_robot];
  return {b.pos.x, b.pos.y, b.angle};
}

pose arena_world::enemy() const noexcept {
  const body& b = impl_->bodies[b_enemy];
  return {b.pos.x, b.pos.y, b.angle};
}

double arena_world::odometry() const noexcept {
  return impl_->odometry;
}
double arena_world::battery() const noexcept {
  return impl_->battery;
}
bool arena_world::gripper_ok() const noexcept {
  return impl_->gripper_ok;
}
bool arena_world::at_base() const noexcept {
  return impl_->at_base();
}
std::span<const double> arena_world::ranges() const noexcept {
  return impl_->ranges;
}

bool arena_world::sees(arena_object o) const noexcept {
  return impl_->seen[static_cast<std::size_t>(o)];
}

double arena_world::gap(arena_object o) const noexcept {
  return impl_->gaps[static_cast<std::size_t>(o)];
}

void arena_world::start_supply(arena_object unit) {
  if (unit == arena_object::enemy)
    throw model_error("arena_world: the enemy is not a unit to supply");
  impl_->target = unit;
  impl_->supply_active = true;
  impl_->supply_contact = 0.0;
  impl_->supply_approach = 0.0;
  impl_->supply_done = impl_->supply_fail = false;
  impl_->supply_fail_at =
      detail::exponential_always_drawn(impl_->g_supply, impl_->s.supply.fail_rate);
}

double arena_world::supply_contact_time() const noexcept {
  return impl_->supply_contact;
}
bool arena_world::supply_finished() const noexcept {
  return impl_->supply_done;
}
bool arena_world::supply_failed() const noexcept {
  return impl_->supply_fail;
}
double arena_world::robot_health() const noexcept {
  return impl_->robot_health;
}
double arena_world::enemy_health() const noexcept {
  return impl_->enemy_health;
}
bool arena_world::enemy_defeated() const noexcept {
  return impl_->enemy_defeated;
}

void arena_world::defeat_enemy() noexcept {
  impl_->enemy_defeated = true;
  impl_->seen[2] = false;
}

void arena_world::place_robot(const pose& p) {
  body& b = impl_->bodies[b_robot];
  b.pos = Enki::Point(p.x, p.y);
  b.angle = p.angle;
  b.speed = Enki::Vector(0.0, 0.0);
  b.angSpeed = 0.0;
  b.leftSpeed = b.rightSpeed = 0.0;
  impl_->sense();
}

void arena_world::place_enemy(const pose& p) {
  body& b = impl_->bodies[b_enemy];
  b.pos = Enki::Point(p.x, p.y);
  b.angle = p.angle;
  b.speed = Enki::Vector(0.0, 0.0);
  b.angSpeed = 0.0;
  impl_->sense();
}

}  // namespace musel
