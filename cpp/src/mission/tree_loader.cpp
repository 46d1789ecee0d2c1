#include "sylva/mission/tree_loader.hpp"

#include <yaml-cpp/yaml.h>

#include <set>

#include "sylva/core/config.hpp"
#include "sylva/core/error.hpp"

namespace sylva::mission {
namespace {

const std::set<std::string>& controlTypes() {
  static const std::set<std::string> types{"Sequence", "ReactiveSequence", "Fallback", "ReactiveFallback",
                                           "Parallel"};
  return types;
}
const std::set<std::string>& decoratorTypes() {
  static const std::set<std::string> types{"Retry", "Timeout", "Repeat", "Inverter", "ForceSuccess",
                                           "ForceFailure"};
  return types;
}

class Builder {
 public:
  using Leaves = std::map<std::string, NodeFactory::LeafBuilder>;
  Builder(const Leaves& leaves, std::string source, YAML::Node subtrees)
      : leaves_(leaves), source_(std::move(source)), subtrees_(std::move(subtrees)) {}

  std::unique_ptr<TreeNode> build(const YAML::Node& node, const std::string& path) {
    if (!node.IsMap()) fail(node, path, "a node must be a mapping with a 'type'");
    const YAML::Node type_node = node["type"];
    if (!type_node || !type_node.IsScalar()) fail(node, path, "a node needs a scalar 'type'");
    const std::string type = type_node.as<std::string>();
    const std::string name = node["name"] ? node["name"].as<std::string>() : type;
    const std::string here = path + "/" + name;

    if (type == "SubTree") return buildSubTree(node, here);
    if (controlTypes().count(type)) return buildControl(type, name, node, here);
    if (decoratorTypes().count(type)) return buildDecorator(type, name, node, here);
    if (leaves_.count(type)) return buildLeaf(type, name, node, here);

    std::string known = "built-in:";
    for (const auto& t : controlTypes()) known += " " + t;
    for (const auto& t : decoratorTypes()) known += " " + t;
    known += " SubTree; registered:";
    for (const auto& kv : leaves_) known += " " + kv.first;
    fail(type_node, here, "unknown node type '" + type + "' (" + known + ")");
  }

 private:
  [[noreturn]] void fail(const YAML::Node& node, const std::string& path, const std::string& what) const {
    std::string where = source_;
    if (node.Mark().line >= 0) where += " line " + std::to_string(node.Mark().line + 1);
    throw InvalidArgument(where + " (" + path + "): " + what);
  }

  NodeParams scalarParams(const YAML::Node& node, const std::string& path,
                          const std::set<std::string>& structural) const {
    NodeParams params;
    for (const auto& kv : node) {
      const std::string key = kv.first.as<std::string>();
      if (structural.count(key)) continue;
      if (!kv.second.IsScalar()) fail(kv.second, path, "parameter '" + key + "' must be a scalar");
      params[key] = kv.second.as<std::string>();
    }
    return params;
  }

  void rejectUnknownKeys(const YAML::Node& node, const std::string& path, const std::set<std::string>& allowed) const {
    for (const auto& kv : node) {
      const std::string key = kv.first.as<std::string>();
      if (!allowed.count(key)) fail(kv.first, path, "unexpected key '" + key + "'");
    }
  }

  std::unique_ptr<TreeNode> buildControl(const std::string& type, const std::string& name, const YAML::Node& node,
                                         const std::string& path) {
    rejectUnknownKeys(node, path, {"type", "name", "children", "success_threshold"});
    const YAML::Node kids = node["children"];
    if (!kids || !kids.IsSequence() || kids.size() == 0) fail(node, path, type + " needs a non-empty 'children' list");
    std::unique_ptr<TreeNode> control;
    if (type == "Sequence") control = std::make_unique<Sequence>(name);
    if (type == "ReactiveSequence") control = std::make_unique<ReactiveSequence>(name);
    if (type == "Fallback") control = std::make_unique<Fallback>(name);
    if (type == "ReactiveFallback") control = std::make_unique<ReactiveFallback>(name);
    if (type == "Parallel") {
      const NodeParams p = scalarParams(node, path, {"type", "name", "children"});
      const int threshold = paramInt(p, "success_threshold", static_cast<int>(kids.size()), path);
      if (threshold < 1 || threshold > static_cast<int>(kids.size())) {
        fail(node, path, "success_threshold must be in [1, number of children]");
      }
      control = std::make_unique<Parallel>(name, threshold);
    }
    for (std::size_t i = 0; i < kids.size(); ++i) control->addChild(build(kids[i], path));
    return control;
  }

  std::unique_ptr<TreeNode> buildDecorator(const std::string& type, const std::string& name, const YAML::Node& node,
                                           const std::string& path) {
    const NodeParams p = scalarParams(node, path, {"type", "name", "child"});
    const YAML::Node child = node["child"];
    if (!child) fail(node, path, type + " needs a 'child'");
    std::unique_ptr<TreeNode> deco;
    try {
      if (type == "Retry") {
        rejectUnknownKeys(node, path, {"type", "name", "child", "attempts"});
        deco = std::make_unique<Retry>(name, paramInt(p, "attempts", 3, path));
      } else if (type == "Timeout") {
        rejectUnknownKeys(node, path, {"type", "name", "child", "timeout_s"});
        if (!p.count("timeout_s")) fail(node, path, "Timeout needs 'timeout_s'");
        deco = std::make_unique<Timeout>(name, paramDouble(p, "timeout_s", 0.0, path));
      } else if (type == "Repeat") {
        rejectUnknownKeys(node, path, {"type", "name", "child", "count"});
        deco = std::make_unique<Repeat>(name, paramInt(p, "count", -1, path));
      } else {
        rejectUnknownKeys(node, path, {"type", "name", "child"});
        if (type == "Inverter") deco = std::make_unique<Inverter>(name);
        if (type == "ForceSuccess") deco = std::make_unique<ForceSuccess>(name);
        if (type == "ForceFailure") deco = std::make_unique<ForceFailure>(name);
      }
    } catch (const InvalidArgument& e) {
      fail(node, path, e.what());
    }
    deco->addChild(build(child, path));
    return deco;
  }

  std::unique_ptr<TreeNode> buildLeaf(const std::string& type, const std::string& name, const YAML::Node& node,
                                      const std::string& path) {
    const NodeParams p = scalarParams(node, path, {"type", "name"});
    std::unique_ptr<TreeNode> leaf;
    try {
      leaf = leaves_.at(type)(name, p);
    } catch (const InvalidArgument& e) {
      fail(node, path, e.what());
    }
    if (!leaf) fail(node, path, "the builder of leaf type '" + type + "' returned no node");
    return leaf;
  }

  std::unique_ptr<TreeNode> buildSubTree(const YAML::Node& node, const std::string& path) {
    rejectUnknownKeys(node, path, {"type", "name", "id"});
    if (!node["id"]) fail(node, path, "SubTree needs an 'id'");
    const std::string id = node["id"].as<std::string>();
    if (!subtrees_ || !subtrees_[id]) fail(node, path, "no subtree '" + id + "' under 'subtrees'");
    if (expanding_.count(id)) fail(node, path, "subtree '" + id + "' includes itself");
    expanding_.insert(id);
    auto built = build(subtrees_[id], path);
    expanding_.erase(id);
    return built;
  }

  const Leaves& leaves_;
  std::string source_;
  YAML::Node subtrees_;
  std::set<std::string> expanding_;
};

}  // namespace

void NodeFactory::registerLeaf(const std::string& type, LeafBuilder builder) {
  require(!type.empty(), "NodeFactory::registerLeaf: type must not be empty");
  require(static_cast<bool>(builder), "NodeFactory::registerLeaf: builder of '" + type + "' must be set");
  require(!controlTypes().count(type) && !decoratorTypes().count(type) && type != "SubTree",
          "NodeFactory::registerLeaf: '" + type + "' is a built-in node type");
  leaves_[type] = std::move(builder);
}

std::vector<std::string> NodeFactory::leafTypes() const {
  std::vector<std::string> types;
  for (const auto& kv : leaves_) types.push_back(kv.first);
  return types;
}

std::unique_ptr<TreeNode> NodeFactory::buildFromYaml(const std::string& yaml_text, const std::string& source) const {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw InvalidArgument(source + ": not valid YAML: " + e.what());
  }
  if (!root.IsMap() || !root["tree"]) throw InvalidArgument(source + ": a behavior tree file needs a top-level 'tree'");
  for (const auto& kv : root) {
    const std::string key = kv.first.as<std::string>();
    if (key != "tree" && key != "subtrees") {
      throw InvalidArgument(source + " line " + std::to_string(kv.first.Mark().line + 1) + ": unexpected top-level key '" +
                            key + "' (expected 'tree' and optionally 'subtrees')");
    }
  }
  Builder builder(leaves_, source, root["subtrees"]);
  return builder.build(root["tree"], "");
}

std::unique_ptr<TreeNode> NodeFactory::buildFromFile(const std::string& path) const {
  return buildFromYaml(readTextFile(path), path);
}

double paramDouble(const NodeParams& params, const std::string& key, double fallback, const std::string& node) {
  auto it = params.find(key);
  if (it == params.end()) return fallback;
  try {
    std::size_t used = 0;
    const double v = std::stod(it->second, &used);
    if (used != it->second.size()) throw std::invalid_argument(key);
    return v;
  } catch (const std::exception&) {
    throw InvalidArgument("node " + node + ": parameter '" + key + "' = '" + it->second + "' is not a number");
  }
}

int paramInt(const NodeParams& params, const std::string& key, int fallback, const std::string& node) {
  auto it = params.find(key);
  if (it == params.end()) return fallback;
  try {
    std::size_t used = 0;
    const int v = std::stoi(it->second, &used);
    if (used != it->second.size()) throw std::invalid_argument(key);
    return v;
  } catch (const std::exception&) {
    throw InvalidArgument("node " + node + ": parameter '" + key + "' = '" + it->second + "' is not an integer");
  }
}

}  // namespace sylva::mission
