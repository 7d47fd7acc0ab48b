// MegaLoc against independent truth: the tiny fixture (official code, small widths, real key
// names) must reproduce the official descriptors, backbone outputs and similarity within
// max|ours - ref| <= 1e-4 * max|ref|; the real architecture's key list must bind (both key
// layouts); the size rule, the Sinkhorn transport and the resizes are checked against closed forms.
#include "models/megaloc.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <numeric>

#include "core/check.h"
#include "core/fs.h"
#include "core/safetensors.h"
#include "nn/conv.h"
#include "test_util.h"

namespace gth::models {
namespace {

constexpr double kTolerance = 1e-4;

std::string Fixture(const std::string& name) { return testing::DataPath("fixtures/" + name); }

struct TinyFixture {
  static TinyFixture& Get() {
    static TinyFixture f;
    return f;
  }
  std::unique_ptr<WeightSource> source;
  std::unique_ptr<MegalocModel> model;
  std::unique_ptr<SafetensorsFile> expected;
  MegalocOutputs out;

 private:
  TinyFixture() {
    source = OpenSafetensorsSource(Fixture("megaloc_tiny.safetensors"));
    model = std::make_unique<MegalocModel>(
        MegalocModel::Load(*source, MegalocConfig::FromJsonFile(Fixture("megaloc_tiny.json"))));
    expected = std::make_unique<SafetensorsFile>(
        SafetensorsFile::Open(Fixture("megaloc_tiny_expected.safetensors")));
    MegalocRunOptions options;
    options.keep_backbone = true;
    out = RunMegaloc(*model, expected->GetFloat("inputs/normalized"), options);
  }
};

Tensor Similarity(const Tensor& d) {
  const int64_t s = d.dim(0), n = d.dim(1);
  Tensor sim({s, s});
  for (int64_t i = 0; i < s; ++i)
    for (int64_t j = 0; j < s; ++j) {
      float acc = 0;
      for (int64_t k = 0; k < n; ++k) acc += d[i * n + k] * d[j * n + k];
      sim[i * s + j] = acc;
    }
  return sim;
}

void ExpectNearFixture(const Tensor& ours, const std::string& key) {
  const Tensor ref = TinyFixture::Get().expected->GetFloat(key);
  const Difference d = Compare(ours, ref);
  std::printf("  %-24s max|ours-ref| / max|ref| = %.3g\n", key.c_str(), d.relative());
  EXPECT_TRUE(testing::TensorNear(ours, ref, kTolerance)) << key;
}

TEST(MegalocTiny, ConfigAndWeightsBind) {
  const MegalocModel& m = *TinyFixture::Get().model;
  EXPECT_EQ(m.config().backbone.embed_dim, 64);
  EXPECT_EQ(m.config().backbone.depth, 2);
  EXPECT_EQ(m.config().salad.num_clusters, 8);
  EXPECT_EQ(m.config().salad.cluster_dim, 8);
  EXPECT_EQ(m.config().salad.token_dim, 16);
  EXPECT_EQ(m.config().feat_dim, 48);
  EXPECT_EQ(m.backbone_prefix(), "backbone.");
  EXPECT_TRUE(m.backbone().register_tokens.numel() == 0);
}

TEST(MegalocTiny, ReproducesTheFixture) {
  const MegalocOutputs& out = TinyFixture::Get().out;
  EXPECT_EQ(out.run_height, 98);
  EXPECT_EQ(out.run_width, 126);
  ExpectNearFixture(out.descriptor, "descriptor");
  ExpectNearFixture(out.patch_features, "backbone/patch_features");
  ExpectNearFixture(out.cls_token, "backbone/cls_token");
  ExpectNearFixture(Similarity(out.descriptor), "similarity");
}

TEST(MegalocTiny, DescriptorsAreUnitRows) {
  const Eigen::MatrixXf d = MegalocDescriptors(
      *TinyFixture::Get().model, TinyFixture::Get().expected->GetFloat("inputs/normalized"));
  ASSERT_EQ(d.rows(), 4);
  ASSERT_EQ(d.cols(), 48);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(d.row(i).norm(), 1.0f, 1e-6f);
  const Tensor& ref = TinyFixture::Get().out.descriptor;
  for (int i = 0; i < 4; ++i)
    for (int k = 0; k < 48; ++k)
      EXPECT_NEAR(d(i, k), ref[i * 48 + k], 1e-6f);  // GEMM threading may reorder sums
}

// The legacy checkpoint layout (backbone.model.*, plus the unused mask_token) gives the same model.
TEST(MegalocTiny, LegacyKeyLayout) {
  TempDirectory tmp;
  const std::string path = (tmp.path() / "legacy.safetensors").string();
  SafetensorsWriter writer;
  const SafetensorsFile tiny = SafetensorsFile::Open(Fixture("megaloc_tiny.safetensors"));
  for (const TensorInfo& t : tiny.tensors()) {
    std::string name = t.name;
    if (name.rfind("backbone.", 0) == 0) name = "backbone.model." + name.substr(9);
    writer.Add(name, tiny.GetFloat(t.name));
  }
  writer.Add("backbone.model.mask_token", Tensor({1, 64}));
  writer.Write(path);
  auto source = OpenSafetensorsSource(path);
  const MegalocModel legacy =
      MegalocModel::Load(*source, MegalocConfig::FromJsonFile(Fixture("megaloc_tiny.json")));
  EXPECT_EQ(legacy.backbone_prefix(), "backbone.model.");
  const MegalocOutputs out =
      RunMegaloc(legacy, TinyFixture::Get().expected->GetFloat("inputs/normalized"));
  EXPECT_TRUE(testing::TensorNear(out.descriptor, TinyFixture::Get().out.descriptor, 1e-6));
}

TEST(MegalocFull, RealKeyListBindsBothLayouts) {
  const MegalocConfig config = MegalocConfig::FromJsonFile(Fixture("megaloc_full.json"));
  std::map<std::string, Shape> keys = ParseKeyList(Fixture("megaloc_keys.txt"));
  ASSERT_EQ(keys.size(), 189u);
  auto source = ShapeOnlySource(keys, "megaloc_keys.txt");
  const MegalocModel m = MegalocModel::Load(*source, config);
  EXPECT_EQ(m.parameter_count(), 228639553);  // docs/megaloc.md §6
  EXPECT_EQ(m.config().feat_dim, 8448);
  EXPECT_EQ(m.config().salad_dim(), 16640);
  EXPECT_EQ(m.config().backbone.img_size, 518);
  std::map<std::string, Shape> legacy;
  for (const auto& [name, shape] : keys)
    legacy[name.rfind("backbone.", 0) == 0 ? "backbone.model." + name.substr(9) : name] = shape;
  legacy["backbone.model.mask_token"] = {1, 768};
  auto legacy_source = ShapeOnlySource(legacy, "legacy keys");
  EXPECT_EQ(MegalocModel::Load(*legacy_source, config).parameter_count(), 228639553 + 768);
}

TEST(MegalocFull, MismatchesAreNamed) {
  std::map<std::string, Shape> keys = ParseKeyList(Fixture("megaloc_keys.txt"));
  keys.erase("aggregator.agg.dust_bin");
  keys["backbone.blocks.3.ls1.gamma"] = {767};
  keys["extra.tensor"] = {1};
  auto source = ShapeOnlySource(keys, "broken.safetensors");
  try {
    MegalocModel::Load(*source);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("broken.safetensors"), std::string::npos) << msg;
    EXPECT_NE(msg.find("missing tensor 'aggregator.agg.dust_bin'"), std::string::npos) << msg;
    EXPECT_NE(msg.find("backbone.blocks.3.ls1.gamma"), std::string::npos) << msg;
    EXPECT_NE(msg.find("unexpected tensor 'extra.tensor'"), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
  // A config that disagrees with the weights names both.
  auto good = ShapeOnlySource(ParseKeyList(Fixture("megaloc_keys.txt")), "megaloc.safetensors");
  MegalocConfig tiny = MegalocConfig::FromJsonFile(Fixture("megaloc_tiny.json"));
  try {
    MegalocModel::Load(*good, tiny);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(
                  "the config says backbone.embed_dim = 64 but the weights have 768"),
              std::string::npos)
        << e.what();
  }
  // Not a MegaLoc checkpoint at all.
  auto vggt = OpenSafetensorsSource(Fixture("vggt_tiny.safetensors"));
  EXPECT_THROW(MegalocModel::Load(*vggt), Error);
}

TEST(MegalocConfigFile, BadValuesAreNamed) {
  EXPECT_THROW(MegalocConfig::FromJsonText("[1]", "c.json"), Error);
  try {
    MegalocConfig::FromJsonText(R"({"model": "vggt"})", "c.json");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("c.json"), std::string::npos);
  }
  try {
    MegalocConfig::FromJsonText(R"({"backbone": {"interpolate_antialias": true}})", "c.json");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("c.json: backbone.interpolate_antialias"),
              std::string::npos)
        << e.what();
  }
  try {
    MegalocConfig::FromJsonText(R"({"salad": {"num_clusters": "many"}})", "c.json");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("salad.num_clusters"), std::string::npos) << e.what();
  }
}

// --- MegaLoc's input-size rule (docs/megaloc.md §2)

TEST(MegalocInputSize, MultiplesOf14AreKeptOthersRoundedHalfToEven) {
  const MegalocConfig c;  // 64 clusters
  int64_t h = 0, w = 0;
  MegalocInputSize(c, 322, 322, "x", &h, &w);
  EXPECT_EQ(h, 322);
  EXPECT_EQ(w, 322);
  MegalocInputSize(c, 480, 640, "x", &h, &w);  // 34.29 -> 34, 45.71 -> 46
  EXPECT_EQ(h, 476);
  EXPECT_EQ(w, 644);
  // Python round: 21 / 14 = 1.5 -> 2, 35 / 14 = 2.5 -> 2, 49 / 14 = 3.5 -> 4; a side that is a
  // multiple of 14 stays when only the other one is off.
  MegalocConfig tiny;
  tiny.salad.num_clusters = 2;
  MegalocInputSize(tiny, 21, 140, "x", &h, &w);
  EXPECT_EQ(h, 28);
  EXPECT_EQ(w, 140);
  MegalocInputSize(tiny, 35, 49, "x", &h, &w);
  EXPECT_EQ(h, 28);
  EXPECT_EQ(w, 56);
}

TEST(MegalocInputSize, TooFewPatchesForTheClustersIsAnError) {
  const MegalocConfig c;
  int64_t h = 0, w = 0;
  MegalocInputSize(c, 126, 126, "x", &h, &w);  // 81 > 64: the smallest square input
  try {
    MegalocInputSize(c, 112, 112, "photo.jpg", &h,
                     &w);  // 8 x 8 = 64: log(0) in the dustbin marginal
    FAIL() << "expected an error";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("photo.jpg"), std::string::npos) << msg;
    EXPECT_NE(msg.find("64 patches"), std::string::npos) << msg;
    EXPECT_NE(msg.find("126x126"), std::string::npos) << msg;
  }
  EXPECT_THROW(MegalocInputSize(c, 100, 60, "x", &h, &w), Error);  // 7 x 4 = 28
  EXPECT_THROW(MegalocInputSize(c, 6, 6, "x", &h, &w), Error);     // rounds to 0 x 0
}

TEST(MegalocTiny, TooSmallInputIsRejectedByRun) {
  // 8 clusters: 28 x 42 gives 2 x 3 = 6 patches.
  Tensor x = Tensor::Full({1, 3, 28, 42}, 0.1f);
  EXPECT_THROW(RunMegaloc(*TinyFixture::Get().model, x), Error);
  Tensor bad = Tensor::Full({1, 4, 98, 126}, 0.1f);
  EXPECT_THROW(RunMegaloc(*TinyFixture::Get().model, bad), Error);
}

TEST(MegalocTiny, OffSizeInputsAreResizedFirst) {
  // A 100 x 130 input runs at 98 x 126 after the antialiased bilinear resize, so it must give what
  // the model gives on the resized tensor.
  const Tensor base = TinyFixture::Get()
                          .expected->GetFloat("inputs/normalized")
                          .Narrow0(0, 1)
                          .Reshape({3, 98, 126});
  Tensor big = nn::ResizeBilinearAntialias(base, 100, 130).Reshape({1, 3, 100, 130});
  const MegalocOutputs a = RunMegaloc(*TinyFixture::Get().model, big);
  EXPECT_EQ(a.run_height, 98);
  EXPECT_EQ(a.run_width, 126);
  Tensor resized =
      nn::ResizeBilinearAntialias(big.Reshape({3, 100, 130}), 98, 126).Reshape({1, 3, 98, 126});
  const MegalocOutputs b = RunMegaloc(*TinyFixture::Get().model, resized);
  EXPECT_TRUE(testing::TensorNear(a.descriptor, b.descriptor, 1e-6));
  EXPECT_GT(a.seconds.count("resize"), 0u);
}

// --- SALAD pieces against closed forms

TEST(Sinkhorn, EqualScoresGiveTheUniformPlan) {
  // With every score (and the dustbin) equal to c, u_k = log a_k - c - log n and v_j = 0 at every
  // iteration, so P_kj = a_k (n + m) / n = 1 / n for the clusters and (n - m) / n for the dustbin.
  const int64_t m = 4, n = 10;
  std::vector<float> s(m * n, 0.7f);
  const Tensor p = SinkhornAssignment(s.data(), m, n, 0.7f, 3);
  for (int64_t i = 0; i < m * n; ++i) EXPECT_NEAR(p[i], 1.0 / n, 1e-7);
}

TEST(Sinkhorn, RowConstantsAndTheDustbinValueCancel) {
  // u is updated first and absorbs any constant added to a row of M: u_k = log a_k - c_k - ... So
  // adding c_k to cluster row k, or changing the (row-constant) dustbin score, leaves P unchanged.
  const int64_t m = 3, n = 7;
  std::vector<float> s(m * n), shifted(m * n);
  for (int64_t i = 0; i < m * n; ++i) s[i] = static_cast<float>(std::sin(1.3 * i) * 3);
  for (int64_t i = 0; i < m * n; ++i) shifted[i] = s[i] + static_cast<float>(i / n) * 2.5f - 1.0f;
  const Tensor p = SinkhornAssignment(s.data(), m, n, 0.5f, 3);
  const Tensor q = SinkhornAssignment(shifted.data(), m, n, -4.0f, 3);
  EXPECT_TRUE(testing::TensorNear(q, p, 1e-5));
  // Each column of the full plan sums to 1 and the dustbin entry is positive, so the clusters'
  // share of a column lies in (0, 1).
  for (int64_t j = 0; j < n; ++j) {
    double col = 0;
    for (int64_t k = 0; k < m; ++k) col += p[k * n + j];
    EXPECT_GT(col, 0.0);
    EXPECT_LT(col, 1.0);
  }
}

TEST(Salad, DoesNotDependOnPatchOrder) {
  const MegalocModel& model = *TinyFixture::Get().model;
  const Tensor& feat = TinyFixture::Get().out.patch_features;  // [4, 64, 7, 9]
  const int64_t c = 64, n = 63;
  std::vector<float> tokens(n * c), shuffled(n * c);
  for (int64_t j = 0; j < n; ++j)
    for (int64_t ch = 0; ch < c; ++ch) tokens[j * c + ch] = feat[ch * n + j];
  std::vector<int64_t> perm(n);
  std::iota(perm.begin(), perm.end(), 0);
  std::reverse(perm.begin(), perm.end());
  std::rotate(perm.begin(), perm.begin() + 17, perm.end());
  for (int64_t j = 0; j < n; ++j)
    std::copy(tokens.begin() + perm[j] * c, tokens.begin() + (perm[j] + 1) * c,
              shuffled.begin() + j * c);
  const float* cls = TinyFixture::Get().out.cls_token.data();
  const Tensor a = SaladAggregate(model.salad(), model.config(), tokens.data(), n, cls);
  const Tensor b = SaladAggregate(model.salad(), model.config(), shuffled.data(), n, cls);
  EXPECT_TRUE(testing::TensorNear(a, b, 1e-6));
  double norm = 0;
  for (int64_t i = 0; i < a.numel(); ++i) norm += a[i] * a[i];
  EXPECT_NEAR(norm, 1.0, 1e-6);
}

// --- the two resizes MegaLoc adds (nn/conv.h), against closed forms

TEST(ResizeBilinearAntialias, TwoToOneIsTheOneThreeThreeOneFilter) {
  // Scale 2: support 2, output i has centre 2i + 1 and taps 2i-1 .. 2i+2 with triangle weights
  // 0.25, 0.75, 0.75, 0.25 (normalised to 1/8, 3/8, 3/8, 1/8); the first output loses tap -1.
  Tensor x({1, 1, 8});
  for (int i = 0; i < 8; ++i) x[i] = static_cast<float>(i * i);
  const Tensor y = nn::ResizeBilinearAntialias(x, 1, 4);
  EXPECT_NEAR(y[0], (0.75 * 0 + 0.75 * 1 + 0.25 * 4) / 1.75, 1e-6);
  for (int i = 1; i < 3; ++i) {
    const int a = 2 * i - 1;
    EXPECT_NEAR(y[i],
                (1.0 * a * a + 3.0 * (a + 1) * (a + 1) + 3.0 * (a + 2) * (a + 2) +
                 1.0 * (a + 3) * (a + 3)) /
                    8,
                1e-5);
  }
  // Same size is the identity.
  Tensor r({2, 3, 5});
  for (int64_t i = 0; i < r.numel(); ++i) r[i] = std::cos(0.7 * i);
  EXPECT_TRUE(testing::TensorNear(nn::ResizeBilinearAntialias(r, 3, 5), r, 0.0));
}

TEST(ResizeBicubicScaleFactor, MapsCoordinatesWithOneOverTheScaleFactor) {
  // docs/megaloc.md §3, written out: output i samples src = (i + 0.5) / s - 0.5, i0 =
  // floor(src), t = src - i0, taps i0-1 .. i0+2 clamped to [0, in-1] with the cubic-convolution
  // weights (A = -0.75) of the distances 1 + t, t, 1 - t, 2 - t.
  auto w = [](double d) {
    const double a = -0.75;
    d = std::fabs(d);
    if (d <= 1) return (a + 2) * d * d * d - (a + 3) * d * d + 1;
    if (d < 2) return a * d * d * d - 5 * a * d * d + 8 * a * d - 4 * a;
    return 0.0;
  };
  const int in = 37;
  Tensor x({1, 1, in});
  for (int j = 0; j < in; ++j) x[j] = static_cast<float>(std::sin(0.37 * j) + 0.01 * j * j);
  for (int cols : {9, 23, 40}) {
    const double s = (cols + 0.1) / 37;  // DINOv2's offset rule
    const Tensor y = nn::ResizeBicubicScaleFactor(x, 1.0, s);
    ASSERT_EQ(y.dim(2), cols);
    for (int i = 0; i < cols; ++i) {
      const double src = (i + 0.5) / s - 0.5, i0 = std::floor(src), t = src - i0;
      const double dist[4] = {1 + t, t, 1 - t, 2 - t};
      double expect = 0;
      for (int k = 0; k < 4; ++k) {
        const int j = std::clamp(static_cast<int>(i0) - 1 + k, 0, in - 1);
        expect += w(dist[k]) * x[j];
      }
      EXPECT_NEAR(y[i], expect, 2e-5) << cols << " " << i;
    }
  }
  // Constants are preserved and the output size is floor(in * s).
  Tensor c = Tensor::Full({2, 37, 37}, 0.3f);
  const Tensor d = nn::ResizeBicubicScaleFactor(c, (7 + 0.1) / 37, (9 + 0.1) / 37);
  ASSERT_EQ(d.shape(), (Shape{2, 7, 9}));
  for (int64_t i = 0; i < d.numel(); ++i) EXPECT_NEAR(d[i], 0.3f, 1e-6);
}

}  // namespace
}  // namespace gth::models
