// Python bindings of sylva::mission: behavior trees with Python leaves, the mission log
// and tree lists. Python mission scripts build trees from YAML with their own actions.
#include "bind_common.hpp"
#include "sylva/mission/async_action.hpp"
#include "sylva/mission/behavior_tree.hpp"
#include "sylva/mission/mission_log.hpp"
#include "sylva/mission/tree_list.hpp"
#include "sylva/mission/tree_loader.hpp"

namespace py = pybind11;
using namespace sylva;
using namespace sylva::mission;

namespace {

/// An AsyncTask backed by any Python object with request(now_s), poll(now_s) ->
/// TaskState, cancel(now_s) and optionally failure_reason(). Holding the Python object
/// here keeps it alive as long as the tree node (a pybind11 trampoline would lose the
/// Python half once the factory function returns).
class PyObjectTask final : public AsyncTask {
 public:
  explicit PyObjectTask(py::object obj) : obj_(std::move(obj)) {
    for (const char* name : {"request", "poll", "cancel"}) {
      if (!py::hasattr(obj_, name)) {
        throw InvalidArgument(std::string("async task object needs a method '") + name + "(now_s)'");
      }
    }
  }
  ~PyObjectTask() override {
    py::gil_scoped_acquire gil;
    obj_ = py::object();
  }
  void request(TickContext& ctx) override {
    py::gil_scoped_acquire gil;
    obj_.attr("request")(ctx.now_s);
  }
  TaskState poll(TickContext& ctx) override {
    py::gil_scoped_acquire gil;
    return obj_.attr("poll")(ctx.now_s).cast<TaskState>();
  }
  void cancel(TickContext& ctx) override {
    py::gil_scoped_acquire gil;
    obj_.attr("cancel")(ctx.now_s);
  }
  std::string failureReason() const override {
    py::gil_scoped_acquire gil;
    if (!py::hasattr(obj_, "failure_reason")) return {};
    return obj_.attr("failure_reason")().cast<std::string>();
  }

 private:
  py::object obj_;
};

/// Python leaf functions take (now_s) and return a NodeStatus (or a bool for conditions).
std::unique_ptr<TreeNode> pythonAction(const std::string& name, py::function tick, py::object halt) {
  Action::HaltFunction on_halt;
  if (!halt.is_none()) {
    on_halt = [halt](TickContext& ctx) {
      py::gil_scoped_acquire gil;
      halt(ctx.now_s);
    };
  }
  return std::make_unique<Action>(
      name,
      [tick](TickContext& ctx) {
        py::gil_scoped_acquire gil;
        return tick(ctx.now_s).cast<NodeStatus>();
      },
      on_halt);
}

}  // namespace

void bind_mission(py::module_& /*root*/, py::module_& m) {
  m.doc() = "Behavior trees, mission logs and tree lists for harvesting missions.";

  py::enum_<NodeStatus>(m, "NodeStatus")
      .value("IDLE", NodeStatus::Idle)
      .value("RUNNING", NodeStatus::Running)
      .value("SUCCESS", NodeStatus::Success)
      .value("FAILURE", NodeStatus::Failure);
  py::enum_<TaskState>(m, "TaskState")
      .value("IDLE", TaskState::Idle)
      .value("REQUESTED", TaskState::Requested)
      .value("ACKNOWLEDGED", TaskState::Acknowledged)
      .value("SUCCEEDED", TaskState::Succeeded)
      .value("FAILED", TaskState::Failed)
      .value("CANCELLED", TaskState::Cancelled);

  py::class_<AsyncActionConfig>(m, "AsyncActionConfig")
      .def(py::init<>())
      .def_readwrite("ack_timeout_s", &AsyncActionConfig::ack_timeout_s)
      .def_readwrite("task_timeout_s", &AsyncActionConfig::task_timeout_s);

  py::class_<NodeFactory>(m, "NodeFactory", "Registers leaf types and builds trees from YAML.")
      .def(py::init<>())
      .def("register_action",
           [](NodeFactory& f, const std::string& type, py::function make_tick) {
             // make_tick(name, params) -> tick(now_s) -> NodeStatus, or (tick, halt)
             f.registerLeaf(type, [make_tick](const std::string& name, const NodeParams& params) {
               py::gil_scoped_acquire gil;
               py::object made = make_tick(name, params);
               if (py::isinstance<py::tuple>(made)) {
                 auto t = made.cast<py::tuple>();
                 return pythonAction(name, t[0].cast<py::function>(), t[1]);
               }
               return pythonAction(name, made.cast<py::function>(), py::none());
             });
           },
           py::arg("type"), py::arg("make_tick"),
           "Registers an Action leaf type: make_tick(name, params) returns tick(now_s) -> NodeStatus, or a "
           "(tick, halt) pair.")
      .def("register_condition",
           [](NodeFactory& f, const std::string& type, py::function make_predicate) {
             f.registerLeaf(type, [make_predicate](const std::string& name, const NodeParams& params) {
               py::gil_scoped_acquire gil;
               py::function pred = make_predicate(name, params).cast<py::function>();
               return std::make_unique<Condition>(name, [pred](TickContext& ctx) {
                 py::gil_scoped_acquire inner;
                 return pred(ctx.now_s).cast<bool>();
               });
             });
           },
           py::arg("type"), py::arg("make_predicate"),
           "Registers a Condition leaf type: make_predicate(name, params) returns predicate(now_s) -> bool.")
      .def("register_async",
           [](NodeFactory& f, const std::string& type, py::function make_task, AsyncActionConfig config) {
             f.registerLeaf(type, [make_task, config](const std::string& name, const NodeParams& params) {
               py::gil_scoped_acquire gil;
               auto task = std::make_shared<PyObjectTask>(make_task(name, params));
               AsyncActionConfig c = config;
               c.ack_timeout_s = paramDouble(params, "ack_timeout_s", c.ack_timeout_s, name);
               c.task_timeout_s = paramDouble(params, "task_timeout_s", c.task_timeout_s, name);
               return std::make_unique<AsyncAction>(name, task, c);
             });
           },
           py::arg("type"), py::arg("make_task"), py::arg("config") = AsyncActionConfig(),
           "Registers an AsyncAction leaf type: make_task(name, params) returns an object with request(now_s), "
           "poll(now_s) -> TaskState, cancel(now_s) and optionally failure_reason(); the node's ack_timeout_s and "
           "task_timeout_s parameters override config.")
      .def_property_readonly("leaf_types", &NodeFactory::leafTypes)
      .def("build_tree",
           [](const NodeFactory& f, const std::string& text, const std::string& source) {
             return std::make_unique<BehaviorTree>(f.buildFromYaml(text, source));
           },
           py::arg("yaml_text"), py::arg("source") = "<python>",
           "The BehaviorTree of a YAML text; ValueError naming source and line for invalid YAML, an unknown type or "
           "a bad parameter.")
      .def("load_tree",
           [](const NodeFactory& f, const std::string& path) { return std::make_unique<BehaviorTree>(f.buildFromFile(path)); },
           py::arg("path"), "The BehaviorTree of a YAML file: OSError if it cannot be read, else as build_tree.");

  py::class_<BehaviorTree>(m, "BehaviorTree")
      .def("tick", &BehaviorTree::tick, py::arg("now_s"))
      .def("halt", &BehaviorTree::halt, py::arg("now_s"))
      .def_property_readonly("status", &BehaviorTree::status)
      .def("describe", &BehaviorTree::describe)
      .def("set_observer",
           [](BehaviorTree& t, py::function fn) {
             t.setObserver([fn](const TreeNode& node, NodeStatus from, NodeStatus to, double now) {
               py::gil_scoped_acquire gil;
               fn(node.name(), node.typeName(), from, to, now);
             });
           },
           py::arg("callback"), "callback(name, type, from_status, to_status, now_s) on every status change.")
      .def("node_status",
           [](const BehaviorTree& t, const std::string& name) {
             const TreeNode* n = t.find(name);
             if (n == nullptr) throw InvalidArgument("BehaviorTree: no node named '" + name + "'");
             return n->status();
           },
           py::arg("name"), "The status of the first node (depth-first) of this name; ValueError if there is none.");

  py::class_<MissionEvent>(m, "MissionEvent")
      .def(py::init<>())
      .def_readwrite("time_s", &MissionEvent::time_s)
      .def_readwrite("tree", &MissionEvent::tree)
      .def_readwrite("task", &MissionEvent::task)
      .def_readwrite("event", &MissionEvent::event)
      .def_readwrite("detail", &MissionEvent::detail)
      .def_readwrite("duration_s", &MissionEvent::duration_s)
      .def_readwrite("values", &MissionEvent::values)
      .def("to_json", &toJsonLine, "The event as one line of JSON (the mission log's format).")
      .def_static("from_json", &fromJsonLine, py::arg("line"),
                  "The event of one JSON line (to_json's format); ValueError naming what is wrong.");
  py::class_<MissionLog>(m, "MissionLog", "JSON-lines mission log, appended and flushed per event.")
      .def(py::init<>())
      .def(py::init<const std::string&>(), py::arg("path"))
      .def("record", &MissionLog::record, py::arg("event"))
      .def_property_readonly("events", &MissionLog::events)
      .def_property_readonly("path", &MissionLog::path)
      .def_static("read", &MissionLog::read, py::arg("path"));
  py::class_<MissionProgress>(m, "MissionProgress")
      .def_readonly("grabbed", &MissionProgress::grabbed)
      .def_readonly("skipped", &MissionProgress::skipped)
      .def("finished", &MissionProgress::finished, py::arg("tree"));
  m.def("progress_from_events", &progressFromEvents, py::arg("events"));
  m.attr("EVENT_TREE_GRABBED") = kEventTreeGrabbed;
  m.attr("EVENT_TREE_SKIPPED") = kEventTreeSkipped;

  py::class_<TargetTree>(m, "TargetTree")
      .def(py::init<>())
      .def(py::init([](const std::string& id, double x, double y, double dbh_m, bool snag) {
             TargetTree t;
             t.id = id;
             t.position_m = {x, y};
             t.dbh_m = dbh_m;
             t.snag = snag;
             return t;
           }),
           py::arg("id"), py::arg("x"), py::arg("y"), py::arg("dbh_m") = std::numeric_limits<double>::quiet_NaN(),
           py::arg("snag") = false)
      .def_readwrite("id", &TargetTree::id)
      .def_readwrite("position_m", &TargetTree::position_m)
      .def_readwrite("dbh_m", &TargetTree::dbh_m)
      .def_readwrite("height_m", &TargetTree::height_m)
      .def_readwrite("snag", &TargetTree::snag,
                     "A standing dead stem broken off with no crown (class 'snag' of a tree list); the target "
                     "selection skips it unless TargetSelectionConfig.keep_snags.")
      .def("__repr__", [](const TargetTree& t) {
        return "TargetTree('" + t.id + "', x=" + std::to_string(t.position_m.x()) + ", y=" +
               std::to_string(t.position_m.y()) + (t.snag ? ", snag=True)" : ")");
      });
  m.def("load_tree_list", &loadTreeList, py::arg("path"));
  m.def("save_tree_list", &saveTreeList, py::arg("path"), py::arg("trees"));
  py::class_<TreeSelectionRule>(m, "TreeSelectionRule")
      .def(py::init<>())
      .def_readwrite("min_dbh_m", &TreeSelectionRule::min_dbh_m)
      .def_readwrite("max_dbh_m", &TreeSelectionRule::max_dbh_m)
      .def_readwrite("corridor", &TreeSelectionRule::corridor)
      .def_readwrite("corridor_half_width_m", &TreeSelectionRule::corridor_half_width_m)
      .def_readwrite("max_trees", &TreeSelectionRule::max_trees);
  m.def("select_trees", &selectTrees, py::arg("inventory"), py::arg("rule"));
}
