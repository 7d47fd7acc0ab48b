// The small VGGTs of the fixtures (official code, small widths, real key names) must reproduce the
// official PyTorch outputs within max|ours - ref| <= 1e-4 * max|ref| for every tensor of every run
// (dense and GoToHunt token selection), and the anchor sets exactly: vggt_tiny (one attention head
// per layer, five runs) and vggt_mh (2 to 4 heads of width 64 everywhere, as in VGGT-1B, so the
// per-head split, q/k norm and RoPE per head are compared too; dense and hunt_k3_s2).
#include <gtest/gtest.h>

#include <map>
#include <memory>

#include "core/fs.h"
#include "core/safetensors.h"
#include "hunt/plan.h"
#include "models/vggt.h"
#include "test_util.h"
#include "vggt_fixture.h"

namespace gth::models {
namespace {

constexpr double kTolerance = 1e-4;

struct RunResult {
  VggtOutputs out;
  hunt::FrameNeighbors neighbors;
};

// Loads a fixture model ("vggt_tiny", "vggt_mh") once and runs each of its runs on first use.
class Fixture {
 public:
  static Fixture& Get(const std::string& model = "vggt_tiny") {
    static std::map<std::string, std::unique_ptr<Fixture>> fixtures;
    std::unique_ptr<Fixture>& f = fixtures[model];
    if (!f) f.reset(new Fixture(model));
    return *f;
  }
  const RunResult& Run(const std::string& name, LayerStore::Backend retain = LayerStore::Backend::kMemory) {
    const std::string key = name + (retain == LayerStore::Backend::kDisk ? "@disk" : "");
    auto it = results_.find(key);
    if (it != results_.end()) return it->second;
    VggtRunOptions ro;
    ro.keep_layers = {0, 2, 9, 23};
    ro.keep_dino_tokens = true;
    ro.retain = retain;
    RunResult r;
    r.out = f_.LayerMajor(hunt::HuntOptions::FromRunJson(f_.runs.at(name), name), ro, &r.neighbors);
    return results_.emplace(key, std::move(r)).first->second;
  }
  const SafetensorsFile& expected() const { return *f_.expected; }
  Tensor Ref(const std::string& key, const Shape& shape) const { return f_.Ref(key, shape); }

 private:
  explicit Fixture(const std::string& model) : f_(model) {}
  VggtFixture f_;
  std::map<std::string, RunResult> results_;
};

struct Case {
  std::string model, run;
};

class VggtParity : public ::testing::TestWithParam<Case> {
 protected:
  Fixture& F() const { return Fixture::Get(GetParam().model); }
  const std::string& Name() const { return GetParam().run; }
};

TEST_P(VggtParity, AggregatorLayers) {
  const RunResult& r = F().Run(Name());
  for (int layer : {0, 2, 9, 23}) {
    char key[64];
    std::snprintf(key, sizeof(key), "%s/agg_%02d", Name().c_str(), layer);
    const Tensor& ours = r.out.aggregated.at(layer);
    EXPECT_TRUE(testing::TensorNear(ours, F().Ref(key, ours.shape()), kTolerance)) << key;
  }
}

TEST_P(VggtParity, CameraHeadIterations) {
  const RunResult& r = F().Run(Name());
  ASSERT_EQ(r.out.pose_enc_iterations.size(), 4u);
  for (int i = 0; i < 4; ++i) {
    const Tensor& ours = r.out.pose_enc_iterations[i];
    const std::string key = Name() + "/pose_enc_iter" + std::to_string(i);
    EXPECT_TRUE(testing::TensorNear(ours, F().Ref(key, ours.shape()), kTolerance)) << key;
  }
  EXPECT_TRUE(testing::TensorNear(r.out.pose_enc, F().Ref(Name() + "/pose_enc", r.out.pose_enc.shape()),
                                  kTolerance));
}

TEST_P(VggtParity, DepthAndPointHeads) {
  const RunResult& r = F().Run(Name());
  const std::string p = Name() + "/";
  const Fixture& f = F();
  EXPECT_TRUE(testing::TensorNear(r.out.depth, f.Ref(p + "depth", r.out.depth.shape()), kTolerance));
  EXPECT_TRUE(testing::TensorNear(r.out.depth_conf, f.Ref(p + "depth_conf", r.out.depth_conf.shape()), kTolerance));
  EXPECT_TRUE(testing::TensorNear(r.out.world_points, f.Ref(p + "world_points", r.out.world_points.shape()), kTolerance));
  EXPECT_TRUE(testing::TensorNear(r.out.world_points_conf, f.Ref(p + "world_points_conf", r.out.world_points_conf.shape()),
                                  kTolerance));
}

TEST_P(VggtParity, AnchorSetsExactly) {
  const std::string key = Name() + "/frame_neighbors";
  const RunResult& r = F().Run(Name());
  if (!F().expected().Has(key)) {
    EXPECT_TRUE(r.neighbors.empty());  // dense run: no selection
    return;
  }
  const TensorInfo& info = F().expected().Info(key);
  std::vector<int64_t> ref = F().expected().GetInt64(key);
  ASSERT_EQ(static_cast<int64_t>(r.neighbors.size()), info.shape[0]);
  for (size_t i = 0; i < r.neighbors.size(); ++i) {
    ASSERT_EQ(static_cast<int64_t>(r.neighbors[i].size()), info.shape[1]);
    for (size_t j = 0; j < r.neighbors[i].size(); ++j)
      EXPECT_EQ(r.neighbors[i][j], ref[i * info.shape[1] + j]) << key << " row " << i;
  }
}

INSTANTIATE_TEST_SUITE_P(Runs, VggtParity,
                         ::testing::Values(Case{"vggt_tiny", "dense"}, Case{"vggt_tiny", "hunt_k3_s2"},
                                           Case{"vggt_tiny", "hunt_k4_s3"}, Case{"vggt_tiny", "anchors_k3"},
                                           Case{"vggt_tiny", "hunt_k3_s2_self"}, Case{"vggt_mh", "dense"},
                                           Case{"vggt_mh", "hunt_k3_s2"}),
                         [](const ::testing::TestParamInfo<Case>& info) { return info.param.model + "_" + info.param.run; });

TEST(VggtTinyParityDino, PatchTokens) {
  const RunResult& r = Fixture::Get().Run("dense");
  EXPECT_TRUE(testing::TensorNear(r.out.dino_patch_tokens, Fixture::Get().expected().GetFloat("inputs/dino_patch_tokens"),
                                  kTolerance));
}

// Streaming the retained layers through a temporary file changes nothing, bit for bit.
TEST(VggtTinyParityDisk, SameOutputsAsInMemory) {
  const RunResult& mem = Fixture::Get().Run("hunt_k3_s2");
  const RunResult& disk = Fixture::Get().Run("hunt_k3_s2", LayerStore::Backend::kDisk);
  EXPECT_TRUE(testing::TensorNear(disk.out.depth, mem.out.depth, 0));
  EXPECT_TRUE(testing::TensorNear(disk.out.world_points, mem.out.world_points, 0));
  EXPECT_TRUE(testing::TensorNear(disk.out.pose_enc, mem.out.pose_enc, 0));
  EXPECT_TRUE(testing::TensorNear(disk.out.aggregated.at(9), mem.out.aggregated.at(9), 0));
}

// The heads' full-resolution tail runs in bands of rows: the fixture's depth head on one frame of
// tokens with bands of 14 rows (5 at 70 px) gives what one band gives.
TEST(VggtTinyDptBands, BandsOfRowsChangeNothing) {
  const VggtFixture f("vggt_tiny");
  const VggtConfig& c = f.model->config();
  const hunt::TokenGrid grid = f.Grid();
  const hunt::TokenGrid one{1, grid.patch_h, grid.patch_w, grid.patch_start};
  const Tensor tokens = testing::RandomNormal({one.tokens_per_frame(), 2 * c.aggregator.embed_dim}, 31);
  const DptFrameInput input = [&](int, int64_t) { return tokens; };
  const int64_t h = f.images.dim(2), w = f.images.dim(3);
  ASSERT_GT(h, 4 * 14);
  ASSERT_LE(h, kDptBandRows);
  const Tensor whole = RunDptHead(f.model->depth_head(), c, input, one, h, w);
  const Tensor banded = RunDptHead(f.model->depth_head(), c, input, one, h, w, nullptr, 14);
  EXPECT_TRUE(testing::TensorNear(banded, whole, 1e-5));
}

// With one frame the official model skips token selection: a GoToHunt plan (local, strided and
// full layers) must give exactly the dense result, and the planner must report dense layers.
TEST(VggtOneFrame, TokenSelectionIsOffAsInTheOfficialModel) {
  const VggtFixture f("vggt_tiny");
  const VggtModel& model = *f.model;
  const Tensor all = f.images;
  Tensor one = Tensor::Empty({1, 3, 70, 98});
  std::copy(all.data(), all.data() + one.numel(), one.data());
  const auto& agg = model.config().aggregator;
  auto run = [&](const hunt::HuntOptions& options, std::vector<hunt::LayerDecision>* decisions) {
    hunt::GlobalAttentionPlanner planner(options, Eigen::MatrixXf::Ones(1, 1), agg.depth,
                                         nn::BlockConfig{agg.num_heads, agg.eps, agg.eps});
    VggtRunOptions ro;
    ro.global_attention = [&](int layer, const hunt::TokenGrid& g, const Tensor& x, const nn::BlockWeights& w,
                              const nn::Rope2d& rope, const int32_t* pos) { return planner.Plan(layer, g, x, w, rope, pos); };
    VggtOutputs out = RunVggt(model, one, ro);
    *decisions = planner.decisions();
    return out;
  };
  std::vector<hunt::LayerDecision> hunt_decisions, dense_decisions;
  const VggtOutputs hunted = run(hunt::HuntOptions::Paper(3, 2, 2, 9, -1, 24), &hunt_decisions);
  const VggtOutputs dense = run(hunt::HuntOptions::Dense(), &dense_decisions);
  EXPECT_TRUE(testing::TensorNear(hunted.depth, dense.depth, 0));
  EXPECT_TRUE(testing::TensorNear(hunted.world_points, dense.world_points, 0));
  EXPECT_TRUE(testing::TensorNear(hunted.pose_enc, dense.pose_enc, 0));
  for (const auto& d : hunt_decisions) EXPECT_EQ(d.kind, hunt::LayerKind::kDense);
}

}  // namespace
}  // namespace gth::models
