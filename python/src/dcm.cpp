// The DCM client for Python: musel::tcp_link (musel/dcm/client.hpp), every request without the
// GIL. musel/dcm.py turns refused requests (error replies) into exceptions by their code.
#include <chrono>
#include <mutex>
#include <optional>

#include "common.hpp"
#include "musel/dcm/client.hpp"

namespace musel::python {

namespace {

// One link and a lock: Python threads may share a Client, the link serves one request at a time.
struct link_py {
  std::unique_ptr<tcp_link> link;
  std::mutex m;
};

py::dict reply_dict(const dcm_reply& r) {
  py::dict d;
  d["ok"] = r.ok;
  d["code"] = r.ok ? py::object(py::none()) : py::object(py::str(r.error));
  d["message"] = r.ok ? py::object(py::none()) : py::object(py::str(r.message));
  d["state"] = r.plant_state;
  d["state_name"] = r.state_name;
  d["supervisor_state"] =
      r.supervisor_state ? py::object(py::int_(*r.supervisor_state)) : py::object(py::none());
  d["enabled"] = r.enabled;
  d["decision"] = r.decision ? py::object(py::str(*r.decision)) : py::object(py::none());
  return d;
}

std::chrono::milliseconds millis(double seconds) {
  return std::chrono::milliseconds(static_cast<std::int64_t>(seconds * 1000.0));
}

template <class F>
auto locked(link_py& l, F&& f) {
  py::gil_scoped_release nogil;
  std::lock_guard<std::mutex> lock(l.m);
  return f(*l.link);
}

}  // namespace

void init_dcm(py::module_& m) {
  py::class_<link_py>(m, "TcpLink", "musel::tcp_link: a session with a DCM server over TCP.")
      .def(py::init([](const std::string& host, std::uint16_t port, const std::string& token,
                       double timeout, double connect_timeout, std::size_t max_line) {
             tcp_link_options o;
             o.token = token;
             o.timeout = millis(timeout);
             o.connect_timeout = millis(connect_timeout);
             o.max_line = max_line;
             auto l = std::make_unique<link_py>();
             py::gil_scoped_release nogil;
             l->link = std::make_unique<tcp_link>(host, port, o);
             return l;
           }),
           py::arg("host"), py::arg("port"), py::arg("token") = "", py::arg("timeout") = 10.0,
           py::arg("connect_timeout") = 5.0, py::arg("max_line") = std::size_t{16} << 20)
      .def("reset",
           [](link_py& l, std::uint64_t seed) {
             return reply_dict(locked(l, [&](tcp_link& t) { return t.reset(seed); }));
           })
      .def("report",
           [](link_py& l, const std::string& event, const std::vector<std::string>& offered) {
             return reply_dict(locked(l, [&](tcp_link& t) { return t.report(event, offered); }));
           })
      .def("decide",
           [](link_py& l, const std::vector<std::string>& offered) {
             return reply_dict(locked(l, [&](tcp_link& t) { return t.decide(offered); }));
           })
      .def("request",
           [](link_py& l, const std::string& line) {
             return locked(l, [&](tcp_link& t) { return t.request(line); });
           })
      .def("probe", [](link_py& l) { return locked(l, [](tcp_link& t) { return t.probe(); }); })
      .def("greeting",
           [](link_py& l) {
             std::lock_guard<std::mutex> lock(l.m);
             return l.link->greeting();
           })
      .def("session",
           [](link_py& l) {
             std::lock_guard<std::mutex> lock(l.m);
             return l.link->session();
           })
      .def("connected",
           [](link_py& l) {
             std::lock_guard<std::mutex> lock(l.m);
             return l.link->connected();
           })
      .def("close", [](link_py& l) { locked(l, [](tcp_link& t) { t.close(); }); })
      .def("reconnect", [](link_py& l) { locked(l, [](tcp_link& t) { t.reconnect(); }); });
}

}  // namespace musel::python
