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

using NodeParams = std::map<std::string, std::string>;

class NodeFactory {
 public:
  using LeafBuilder = std::function<std::unique_ptr<TreeNode>(const std::string& name, const NodeParams& params)>;

  /// Registers a leaf type; replaces an earlier registration of that type.
  void registerLeaf(const std::string& type, LeafBuilder builder);
  bool hasLeaf(const std::string& type) const { return leaves_.count(type) != 0; }
  std::vector<std::string> leafTypes() const;

  std::unique_ptr<TreeNode> buildFromYaml(const std::string& yaml_text, const std::string& source = "<yaml>") const;
  std::unique_ptr<TreeNode> buildFromFile(const std::string& path) const;

 private:
  std::map<std::string, LeafBuilder> leaves_;
};

/// Reads a numeric parameter, InvalidArgument naming node and key when it is not a number.
double paramDouble(const NodeParams& params, const std::string& key, double fallback, const std::string& node);
int paramInt(const NodeParams& params, const std::string& key, int fallback, const std::string& node);

}  // namespace sylva::mission
