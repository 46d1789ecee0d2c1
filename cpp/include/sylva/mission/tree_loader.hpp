#pragma once
// Loads a behavior tree from YAML. The file names the control structure; leaves are
// types the application registers (the mission registers "PlanPath", "Drive", ...).
//
//   tree:                                  # the root node
//     type: Sequence
//     name: harvest
//     children:
//       - {type: NextTree}
//       - type: Retry
//         attempts: 3
//         child: {type: SubTree, id: approach}
//   subtrees:                              # optional, expanded where referenced
//     approach:
//       type: Sequence
//       children: [{type: PlanPath}, {type: Drive, timeout_s: 300}]
//
// Built-in types: Sequence, ReactiveSequence, Fallback, ReactiveFallback, Parallel
// (success_threshold), Retry (attempts), Timeout (timeout_s, child), Repeat (count, -1 =
// until failure), Inverter, ForceSuccess, ForceFailure, SubTree (id). Every other key of
// a leaf is passed to its builder as a string parameter. Errors name the source and line.
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "sylva/mission/behavior_tree.hpp"

namespace sylva::mission {

/// A leaf's parameters as the YAML gives them: key -> value text.
using NodeParams = std::map<std::string, std::string>;

/// Builds behavior trees from YAML: the built-in control and decorator types plus the leaf
/// types the application registers.
class NodeFactory {
 public:
  /// Makes a leaf named `name` from its parameters (InvalidArgument for bad parameters).
  using LeafBuilder = std::function<std::unique_ptr<TreeNode>(const std::string& name, const NodeParams& params)>;

  /// Registers a leaf type; replaces an earlier registration of that type.
  void registerLeaf(const std::string& type, LeafBuilder builder);
  /// Whether a leaf type of this name is registered.
  bool hasLeaf(const std::string& type) const { return leaves_.count(type) != 0; }
  /// The registered leaf types, sorted.
  std::vector<std::string> leafTypes() const;

  /// The tree of a YAML text (the format above). InvalidArgument naming `source` and the line
  /// for invalid YAML, an unknown type, a missing or bad parameter or an unknown subtree.
  std::unique_ptr<TreeNode> buildFromYaml(const std::string& yaml_text, const std::string& source = "<yaml>") const;
  /// The tree of a YAML file: IoError if it cannot be read, else as buildFromYaml.
  std::unique_ptr<TreeNode> buildFromFile(const std::string& path) const;

 private:
  std::map<std::string, LeafBuilder> leaves_;
};

/// Reads a numeric parameter, InvalidArgument naming node and key when it is not a number.
double paramDouble(const NodeParams& params, const std::string& key, double fallback, const std::string& node);
/// Reads an integer parameter, InvalidArgument naming node and key when it is not an integer.
int paramInt(const NodeParams& params, const std::string& key, int fallback, const std::string& node);

}  // namespace sylva::mission
