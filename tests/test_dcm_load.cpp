// Supervisors come from where the operator says (docs/protocol.md, "Load"): plain names in the
// supervisors folder, or inline; a client's path, a secret file, a link out of the folder or to
// a device, an oversized file are refused without quoting what is inside; loads run off the
// I/O thread, so the other sessions are answered meanwhile.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>
#include <vector>

#include "musel/dcm/client.hpp"
#include "musel/dcm/journal.hpp"
#include "musel/dcm/protocol.hpp"
#include "musel/dcm/server.hpp"
#include "musel/error.hpp"
#include "musel/generate/generate.hpp"
#include "musel/io/model_file.hpp"
#include "musel/io/supervisor_file.hpp"
#include "musel/synth/synthesize.hpp"
#include "support/models.hpp"

namespace {

using namespace musel;
using namespace musel::fixtures;
using json = nlohmann::json;
namespace fs = std::filesystem;

dcm_server_config robot_dcm() {
  dcm_server_config c;
  c.plant = costed_robot_plant();
  return c;
}

json load(dcm_connection& c, const std::string& name) {
  return json::parse(c.handle(json{{"type", "load"}, {"supervisor", name}}.dump()));
}

struct folder_fixture {
  fs::path dir = scratch_dir("supervisors");
  fs::path outside = scratch_dir("outside");
  dcm d{robot_dcm()};
  dcm_connection c{d};
  folder_fixture() {
    c.set_load_options({.folder = dir, .max_bytes = 4096});
    const automaton& g = d.plant();
    std::ofstream(dir / "sstar.json") << state_feedback_json(g, synthesize(g).policy);
    std::ofstream(outside / "secret.yaml")
        << "aws_secret_access_key: SECRET-VALUE-1234\nstates: [SECRET-STATE-NAME]\n";
    std::ofstream(dir / "private.yaml")
        << "aws_secret_access_key: SECRET-VALUE-1234\nstates: [SECRET-STATE-NAME]\n";
  }
};

TEST(DcmLoad, APlainNameOfTheFolderLoads) {
  folder_fixture f;
  const json r = load(f.c, "sstar.json");
  EXPECT_EQ(r["type"], "loaded") << r.dump();
  EXPECT_EQ(r["supervisor"], "sstar");
  EXPECT_EQ(f.d.generation(), 2u);
}

TEST(DcmLoad, AClientsPathIsNotAName) {
  folder_fixture f;
  for (const std::string& name :
       {(f.outside / "secret.yaml").string(), std::string("../outside/secret.yaml"),
        std::string(".hidden"), std::string("a/b.yaml"), std::string("")}) {
    const json r = load(f.c, name);
    EXPECT_EQ(r["code"], "load_failed") << name;
    EXPECT_EQ(
        r["message"].get<std::string>().rfind("a supervisor is named by a plain file name", 0), 0u)
        << name << ": " << r.dump();
  }
  EXPECT_EQ(load(f.c, "nowhere.yaml")["message"], "no supervisor 'nowhere.yaml'");
  EXPECT_EQ(f.d.generation(), 1u);
}

TEST(DcmLoad, ASecretFileIsNotQuotedBack) {
  folder_fixture f;
  const json r = load(f.c, "private.yaml");
  EXPECT_EQ(r["code"], "load_failed");
  const std::string m = r["message"];
  EXPECT_EQ(m.find("SECRET"), std::string::npos) << m;
  EXPECT_EQ(m.find("aws_secret"), std::string::npos) << m;
  EXPECT_NE(m.find("'private.yaml' is not a supervisor file: malformed at line 1"),
            std::string::npos)
      << m;
}

TEST(DcmLoad, LinksOutOfTheFolderAndDevicesAreRefusedUnread) {
  folder_fixture f;
  fs::create_symlink(f.outside / "secret.yaml", f.dir / "link.yaml");
  fs::create_symlink("/dev/zero", f.dir / "zero.yaml");
  fs::create_symlink(f.dir / "sstar.json", f.dir / "inside.json");
  EXPECT_EQ(load(f.c, "link.yaml")["message"],
            "'link.yaml' links out of the supervisors folder: refused");
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(load(f.c, "zero.yaml")["message"],
            "'zero.yaml' links out of the supervisors folder: refused");
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(1));
  EXPECT_EQ(load(f.c, "inside.json")["type"], "loaded");  // a link within the folder is fine
  fs::create_directory(f.dir / "sub.yaml");
  EXPECT_EQ(load(f.c, "sub.yaml")["message"], "'sub.yaml' is not a regular file: refused");
}

TEST(DcmLoad, AFileOverTheCapIsRefused) {
  folder_fixture f;
  std::ofstream(f.dir / "big.yaml") << std::string(5000, '#');
  EXPECT_EQ(load(f.c, "big.yaml")["message"],
            "'big.yaml' is larger than 4096 bytes: refused unread");
}

TEST(DcmLoad, WithoutAFolderOnlyInlineLoads) {
  dcm d(robot_dcm());
  dcm_connection c(d);
  EXPECT_NE(load(c, "sstar.json")["message"].get<std::string>().find("no --supervisors DIR"),
            std::string::npos);
  const automaton& g = d.plant();
  const json r = json::parse(c.handle(json{
      {"type", "load"},
      {"inline", state_feedback_json(g, synthesize(g).policy)},
      {"name", "S*"}}.dump()));
  EXPECT_EQ(r["type"], "loaded") << r.dump();
  EXPECT_EQ(r["supervisor"], "S*");
  // An inline supervisor is the client's own text: its errors say everything.
  const json bad = json::parse(
      c.handle(json{{"type", "load"}, {"inline", R"({"enabled":{"nowhere":[]}})"}}.dump()));
  EXPECT_EQ(bad["code"], "load_failed");
  EXPECT_NE(bad["message"].get<std::string>().find("nowhere"), std::string::npos) << bad.dump();
}

TEST(DcmLoad, OtherSessionsAreAnsweredWhileALoadRuns) {
  // A policy of a 4·10⁴-state plant under --decide best: the worker parses some 4 MB of JSON,
  // checks it and solves the closed loop's μ (a third of a second); a robot's round trips
  // meanwhile must not wait for it (their p99 stays that of an idle server's, give or take).
  dcm_server_config c;
  c.plant = random_chain(40'000, 10, 0.90, 0.99, 0.5, 7);
  c.decide = decide_mode::best;
  const automaton g = c.plant;
  const fs::path dir = scratch_dir("supervisors");
  write_file_atomically(dir / "all.json", state_feedback_json(g, permissive(g)));
  dcm_server srv(std::move(c), {.load = {.folder = dir, .max_bytes = std::size_t{1} << 30}});
  srv.start();
  tcp_link_options patient;
  patient.timeout = std::chrono::milliseconds(120'000);
  tcp_link robot("127.0.0.1", srv.port()), op("127.0.0.1", srv.port(), patient);
  std::string event;  // an uncontrollable event of the initial state
  for (const transition& t : g.out(g.initial()))
    if (!g.events().controllable(t.event)) event = g.events().name(t.event);
  ASSERT_FALSE(event.empty());
  std::atomic<bool> done{false};
  std::thread loader([&] {
    op.load("all.json");
    done = true;
  });
  std::vector<double> ms;
  while (!done) {
    const auto t0 = std::chrono::steady_clock::now();
    robot.reset(ms.size());
    ASSERT_TRUE(robot.report(event).ok);
    ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    // A robot between events, not a spinning client: on two cores one would starve the load.
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  loader.join();
  ASSERT_GT(ms.size(), 50u) << "the load was too quick to tell";
  std::sort(ms.begin(), ms.end());
  const double p99 = ms[ms.size() * 99 / 100];
  // Had the load run on the I/O thread, every pair during it would wait for the whole load.
  EXPECT_LT(p99, 20.0) << "p99 " << p99 << " ms during the load";
  EXPECT_EQ(srv.model().generation(), 2u);
  std::cout << "[ load ] " << ms.size() << " robot round-trip pairs during the load: p50 "
            << ms[ms.size() / 2] << " ms, p99 " << p99 << " ms, max " << ms.back() << " ms\n";
  srv.stop();
}

TEST(DcmLoad, WithAStateFolderTheSupervisorInForceSurvivesARestart) {
  // The trial's last finding: a restart forgot the supervisor loaded while running.
  const fs::path state = scratch_dir("state");
  const automaton g = costed_robot_plant();
  const std::string sstar = state_feedback_json(g, synthesize(g).policy);
  const std::string s1 = read_file(robot_file("spec-s1.yaml"));
  auto config = [&] {
    dcm_server_config c = robot_dcm();
    c.state_dir = state;
    return c;
  };
  {
    dcm d(config());
    dcm_connection c(d);
    c.handle(json{{"type", "load"}, {"inline", sstar}, {"name", "S*"}}.dump());
    c.handle(json{{"type", "load"}, {"inline", s1}, {"name", "S1"}}.dump());
    EXPECT_EQ(d.generation(), 3u);
    // A second DCM on the same folder is refused while the first runs.
    EXPECT_THROW(dcm other(config()), journal_error);
  }
  dcm d(config());
  EXPECT_EQ(d.generation(), 3u);
  EXPECT_EQ(d.supervisor_name(), "S1");
  session_link link(d);
  link.reset(1);
  for (const char* e : {"start_mission", "battery_medium", "ignore_anomaly"})
    ASSERT_TRUE(link.report(e).ok);
  EXPECT_EQ(link.report("find_enemy").enabled, std::vector<std::string>{"avoid_enemy"});  // S1's
}

}  // namespace
