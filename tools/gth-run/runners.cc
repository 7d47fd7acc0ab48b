#include "runners.h"

#include <algorithm>
#include <filesystem>

#include "core/check.h"
#include "core/fs.h"
#include "core/log.h"
#include "hunt/diagnostics.h"
#include "hunt/plan.h"

namespace gth::tools {

Tensor Batched(const Tensor& t) {
  Shape s = t.shape();
  s.insert(s.begin(), 1);
  return t.Reshape(s);
}

nlohmann::json LoadRuns(const std::string& path, const nlohmann::json& fallback) {
  if (path.empty()) return fallback;
  nlohmann::json runs = nlohmann::json::parse(ReadTextFile(path), nullptr, false);
  GTH_USER_CHECK(!runs.is_discarded() && runs.is_object() && !runs.empty()) << path << ": expected a JSON object of runs";
  return runs;
}

void AddFrameNeighbors(const std::string& key, const std::vector<std::vector<int>>& rows, SafetensorsWriter* w) {
  size_t k = 0;
  for (const auto& row : rows) k = std::max(k, row.size());
  std::vector<int64_t> flat;
  for (const auto& row : rows)
    for (size_t j = 0; j < k; ++j) flat.push_back(j < row.size() ? row[j] : -1);
  w->AddInt64(key, flat, {static_cast<int64_t>(rows.size()), static_cast<int64_t>(k)});
}

Tensor ReadFrames(const SafetensorsFile& inputs, const std::string& inputs_path) {
  Tensor images = inputs.GetFloat("inputs/images");
  GTH_USER_CHECK(images.ndim() == 5 && images.dim(0) == 1 && images.dim(2) == 3)
      << inputs_path << ": inputs/images has shape " << ShapeToString(images.shape()) << ", expected [1, S, 3, H, W]";
  return images.Reshape({images.dim(1), 3, images.dim(3), images.dim(4)});
}

Eigen::MatrixXf ReadCovisibility(const SafetensorsFile& inputs, const std::string& inputs_path, int64_t frames) {
  if (!inputs.Has("inputs/covisibility")) return {};
  const Tensor cov = inputs.GetFloat("inputs/covisibility");
  GTH_USER_CHECK(cov.ndim() == 2 && cov.dim(0) == frames && cov.dim(1) == frames)
      << inputs_path << ": inputs/covisibility must be [" << frames << ", " << frames << "]";
  return Eigen::Map<const Eigen::Matrix<float, -1, -1, Eigen::RowMajor>>(cov.data(), frames, frames);
}

void PerformRuns(const RunArgs& args, const nlohmann::json& fallback, const Eigen::MatrixXf& similarity,
                 int num_global_layers, const nn::BlockConfig& block, const RunModelFn& run_model,
                 SafetensorsWriter* writer) {
  const nlohmann::json runs = LoadRuns(args.runs_path, fallback);
  if (!args.diagnostics_dir.empty()) std::filesystem::create_directories(args.diagnostics_dir);
  for (auto it = runs.begin(); it != runs.end(); ++it) {
    const std::string name = it.key();
    const hunt::HuntOptions hunt = hunt::HuntOptions::FromRunJson(it.value(), args.runs_path + ": run '" + name + "'");
    GTH_USER_CHECK(!hunt.enabled || similarity.size() || hunt::IsPerLayer(hunt.frames.strategy))
        << args.inputs_path << ": run '" << name << "' selects frames but there is no inputs/covisibility";
    hunt::GlobalAttentionPlanner planner(hunt, similarity, num_global_layers, block);
    if (!args.diagnostics_dir.empty()) planner.EnableDiagnostics(hunt::DiagnosticsOptions{});
    GTH_LOG(kInfo) << "run " << name;
    const std::map<std::string, double> seconds =
        run_model(name, planner, [&](int layer, const hunt::TokenGrid& grid, const Tensor& x, const nn::BlockWeights& w,
                            const nn::Rope2d& rope, const int32_t* pos) {
          return planner.Plan(layer, grid, x, w, rope, pos);
        });
    if (hunt.enabled && !planner.neighbors().empty())
      AddFrameNeighbors(name + "/frame_neighbors", planner.neighbors(), writer);
    if (!args.diagnostics_dir.empty())
      hunt::WriteDiagnostics(args.diagnostics_dir + "/" + name + "_attention", planner.decisions(), "run " + name);
    for (const auto& [stage, sec] : seconds) GTH_LOG(kInfo) << "  " << stage << ": " << sec << " s";
  }
}

}  // namespace gth::tools
