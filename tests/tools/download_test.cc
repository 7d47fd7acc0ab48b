// The new user's first run: tools/download-weights.sh against a local HTTP server on 127.0.0.1
// (success, resume after a cut transfer, checksum mismatch, 404, no network), the weights cache
// library (SHA-256, manifest, checks), `gth-sfm doctor`, and gth-sfm finding (or, with nothing
// there, refusing fast) the cached weights.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include "core/check.h"
#include "core/fs.h"
#include "sfm/weights_cache.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace gth {
namespace {

using testing::BinPath;
using testing::DataPath;
using testing::RunCommand;
using testing::SourcePath;

// ---------------------------------------------------------------------------------------------
// A small HTTP/1.1 file server on 127.0.0.1 (an ephemeral port), one connection at a time, each
// closed after its response. It answers GET and HEAD for the files given to Serve(), honours
// "Range: bytes=N-" and "bytes=N-M" (206, or 416 past the end), and 404s everything else.
// Faults: CutNext(n, bytes) sends the full Content-Length but only `bytes` of the body for the
// next n GETs, then closes; IgnoreRange() answers every GET with the whole file (200).
class TestServer {
 public:
  TestServer() {
    listen_fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    GTH_CHECK(listen_fd_ >= 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    addr.sin_port = 0;
    GTH_CHECK(::bind(listen_fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0);
    GTH_CHECK(::listen(listen_fd_, 8) == 0);
    socklen_t len = sizeof(addr);
    GTH_CHECK(::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&addr), &len) == 0);
    port_ = ntohs(addr.sin_port);
    thread_ = std::thread([this] { Loop(); });
  }
  ~TestServer() {
    stop_ = true;
    thread_.join();
    ::close(listen_fd_);
  }
  std::string Base() const { return "http://127.0.0.1:" + std::to_string(port_) + "/"; }
  void Serve(const std::string& path, std::string bytes) {
    std::lock_guard<std::mutex> lock(mutex_);
    files_[path] = std::move(bytes);
  }
  void CutNext(int responses, size_t after_bytes) {
    std::lock_guard<std::mutex> lock(mutex_);
    cut_responses_ = responses;
    cut_after_ = after_bytes;
  }
  void IgnoreRange() {
    std::lock_guard<std::mutex> lock(mutex_);
    ignore_range_ = true;
  }
  // The Range header of every GET so far ("" where there was none).
  std::vector<std::string> Ranges() {
    std::lock_guard<std::mutex> lock(mutex_);
    return ranges_;
  }

 private:
  void Loop() {
    while (!stop_) {
      pollfd p{listen_fd_, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
      if (fd < 0) continue;
      Handle(fd);
      ::close(fd);
    }
  }

  static void Send(int fd, const char* data, size_t size) {
    while (size > 0) {
      const ssize_t n = ::send(fd, data, size, MSG_NOSIGNAL);
      if (n <= 0) return;
      data += n;
      size -= static_cast<size_t>(n);
    }
  }

  void Handle(int fd) {
    std::string request;
    char buf[4096];
    while (request.find("\r\n\r\n") == std::string::npos && request.size() < 65536) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 5000) <= 0) return;
      const ssize_t n = ::recv(fd, buf, sizeof(buf), 0);
      if (n <= 0) return;
      request.append(buf, static_cast<size_t>(n));
    }
    std::istringstream lines(request);
    std::string method, target, line, range;
    lines >> method >> target;
    std::getline(lines, line);
    while (std::getline(lines, line) && line != "\r") {
      const std::string lower = [&] {
        std::string s = line;
        for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
        return s;
      }();
      if (lower.rfind("range:", 0) == 0) {
        range = line.substr(6);
        range.erase(0, range.find_first_not_of(' '));
        if (!range.empty() && range.back() == '\r') range.pop_back();
      }
    }
    target = target.substr(0, target.find('?'));
    std::string body, status = "200 OK", extra;
    bool cut = false;
    size_t cut_after = 0;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (method == "GET") ranges_.push_back(range);
      auto it = files_.find(target.empty() ? "" : target.substr(1));
      if (it == files_.end()) {
        status = "404 Not Found";
        body = "no such file\n";
      } else {
        const std::string& file = it->second;
        body = file;
        long long first = 0, last = static_cast<long long>(file.size()) - 1;
        if (!range.empty() && !ignore_range_ &&
            std::sscanf(range.c_str(), "bytes=%lld-%lld", &first, &last) >= 1) {
          if (first >= static_cast<long long>(file.size())) {
            status = "416 Range Not Satisfiable";
            extra = "Content-Range: bytes */" + std::to_string(file.size()) + "\r\n";
            body.clear();
          } else {
            last = std::min<long long>(last, static_cast<long long>(file.size()) - 1);
            status = "206 Partial Content";
            extra = "Content-Range: bytes " + std::to_string(first) + "-" + std::to_string(last) +
                    "/" + std::to_string(file.size()) + "\r\n";
            body = file.substr(static_cast<size_t>(first), static_cast<size_t>(last - first + 1));
          }
        }
        if (method == "GET" && cut_responses_ > 0 && status[0] == '2') {
          --cut_responses_;
          cut = true;
          cut_after = std::min(cut_after_, body.size());
        }
      }
    }
    const std::string head = "HTTP/1.1 " + status +
                             "\r\nContent-Length: " + std::to_string(body.size()) +
                             "\r\nAccept-Ranges: bytes\r\n" + extra + "Connection: close\r\n\r\n";
    Send(fd, head.data(), head.size());
    if (method == "HEAD") return;
    Send(fd, body.data(), cut ? cut_after : body.size());
  }

  int listen_fd_ = -1;
  int port_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  std::mutex mutex_;
  std::map<std::string, std::string> files_;
  std::vector<std::string> ranges_;
  int cut_responses_ = 0;
  size_t cut_after_ = 0;
  bool ignore_range_ = false;
};

// ---------------------------------------------------------------------------------------------

std::string ReadBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

void WriteBytes(const fs::path& path, const std::string& bytes) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << bytes;
}

// SHA-256 by coreutils, the independent truth for our own implementation and the script's checks.
std::string Sha256sum(const fs::path& path) {
  std::string out;
  EXPECT_EQ(RunCommand("sha256sum '" + path.string() + "'", &out), 0) << out;
  return out.substr(0, 64);
}

// Every path below `dir`, relative to it.
std::set<std::string> Tree(const fs::path& dir) {
  std::set<std::string> paths;
  if (!fs::exists(dir)) return paths;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    paths.insert(fs::relative(e.path(), dir).string());
  return paths;
}

// The output from the script's error line on ("" when there is none).
std::string ErrorPart(const std::string& out) {
  const size_t at = out.find("download-weights.sh: error:");
  return at == std::string::npos ? std::string() : out.substr(at);
}

// The first line of `text` that contains `needle` ("" when none does).
std::string LineWith(const std::string& text, const std::string& needle) {
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);)
    if (line.find(needle) != std::string::npos) return line;
  return "";
}

int CountLines(const std::string& text) {
  int n = 0;
  for (char c : text) n += c == '\n';
  return n + (!text.empty() && text.back() != '\n');
}

// The environment every run starts from: nothing from the developer's own set-up leaks in
// (weights cache, manifest, mirror, proxies), and HOME is a fresh folder so ~/.cache is ours.
std::string CleanEnv(const fs::path& home) {
  return "env -u GTH_WEIGHTS -u GTH_WEIGHTS_MANIFEST -u GTH_WEIGHTS_BASE_URL -u HF_ENDPOINT -u "
         "GTH_DOWNLOADER "
         "-u GTH_DOWNLOAD_ATTEMPTS -u http_proxy -u https_proxy -u HTTP_PROXY -u HTTPS_PROXY -u "
         "ALL_PROXY -u all_proxy "
         "no_proxy='*' HOME='" +
         home.string() + "' ";
}

constexpr const char* kHubPath = "facebook/VGGT-1B/resolve/main/model.safetensors";

class Download : public ::testing::Test {
 protected:
  void SetUp() override {
    weights_ = ReadBytes(DataPath("fixtures/vggt_tiny.safetensors"));
    ASSERT_GT(weights_.size(), 1000000u);
    sha_ = Sha256sum(DataPath("fixtures/vggt_tiny.safetensors"));
    fs::create_directories(home());
    server_.Serve(kHubPath, weights_);
  }
  fs::path home() const { return tmp_.path() / "home"; }
  fs::path cache() const { return tmp_.path() / "cache"; }
  fs::path cached() const { return cache() / "vggt-1b/model.safetensors"; }

  // A manifest with one row for the tiny fixture, as if it were VGGT-1B.
  std::string Manifest(const std::string& size,
                       const std::string& sha,
                       const std::string& url_path = kHubPath) {
    const fs::path path = tmp_.path() / ("manifest-" + std::to_string(manifests_++) + ".tsv");
    std::ofstream(path)
        << "# test manifest\nvggt\tvggt-1b/model.safetensors\thttps://huggingface.co/" << url_path
        << "\t" << size << "\t" << sha << "\t-\tthe tiny test fixture\n";
    return path.string();
  }
  std::string GoodManifest() { return Manifest(std::to_string(weights_.size()), sha_); }

  // tools/download-weights.sh vggt with the cache, the manifest and the local server.
  // Its output goes to the test log too (ctest -V shows what a user would see).
  int Fetch(const std::string& manifest,
            std::string* out,
            const std::string& env = "GTH_DOWNLOAD_ATTEMPTS=1 ",
            const std::string& url_base = "") {
    const std::string args = "vggt --cache '" + cache().string() + "' --manifest '" + manifest +
                             "' --url-base " + (url_base.empty() ? server_.Base() : url_base);
    const int rc = RunCommand(
        CleanEnv(home()) + env + "bash " + SourcePath("tools/download-weights.sh") + " " + args,
        out);
    std::printf("$ %stools/download-weights.sh %s\n%s[exit %d]\n", env.c_str(), args.c_str(),
                out->c_str(), rc);
    return rc;
  }

  TempDirectory tmp_;
  TestServer server_;
  std::string weights_, sha_;
  int manifests_ = 0;
};

// ---------------------------------------------------------------------------------------------
// The weights-cache library.

TEST(WeightsCache, Sha256MatchesFipsVectorsAndCoreutils) {
  // FIPS 180-2 appendix B and the empty message.
  EXPECT_EQ(sfm::Sha256Hex("", 0),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sfm::Sha256Hex("abc", 3),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  const std::string two_blocks = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";
  EXPECT_EQ(sfm::Sha256Hex(two_blocks.data(), two_blocks.size()),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  const std::string million(1000000, 'a');
  EXPECT_EQ(sfm::Sha256Hex(million.data(), million.size()),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
  // Every padding case (55, 56, 63, 64 bytes ...) and a file read in blocks, against sha256sum.
  TempDirectory tmp;
  for (size_t n : {1u, 55u, 56u, 57u, 63u, 64u, 65u, 119u, 120u, 1000u, 1048577u}) {
    std::string data(n, '\0');
    for (size_t i = 0; i < n; ++i) data[i] = static_cast<char>((i * 131 + 7) & 0xff);
    const fs::path f = tmp.path() / ("n" + std::to_string(n));
    WriteBytes(f, data);
    EXPECT_EQ(sfm::Sha256Hex(data.data(), data.size()), Sha256sum(f)) << n;
    int64_t last = 0;
    EXPECT_EQ(sfm::Sha256File(f.string(),
                              [&](int64_t done, int64_t total) {
                                EXPECT_EQ(total, static_cast<int64_t>(n));
                                last = done;
                              }),
              Sha256sum(f))
        << n;
    EXPECT_EQ(last, static_cast<int64_t>(n));
  }
  EXPECT_EQ(sfm::Sha256File(DataPath("fixtures/vggt_tiny.safetensors")),
            Sha256sum(DataPath("fixtures/vggt_tiny.safetensors")));
}

TEST(WeightsCache, TheRepositoryManifestListsTheThreeModels) {
  const auto entries = sfm::ReadWeightsManifest(SourcePath("tools/weights-manifest.tsv"));
  std::map<std::string, sfm::WeightsEntry> by_path;
  for (const auto& e : entries) by_path[e.path] = e;
  ASSERT_EQ(by_path.count("vggt-1b/model.safetensors"), 1u);
  ASSERT_EQ(by_path.count("vggt-1b/config.json"), 1u);
  ASSERT_EQ(by_path.count("pi3/model.safetensors"), 1u);
  ASSERT_EQ(by_path.count("megaloc/model.safetensors"), 1u);
  EXPECT_EQ(by_path["vggt-1b/model.safetensors"].url,
            "https://huggingface.co/facebook/VGGT-1B/resolve/main/model.safetensors");
  EXPECT_EQ(by_path["vggt-1b/config.json"].url,
            "https://huggingface.co/facebook/VGGT-1B/resolve/main/config.json");
  EXPECT_EQ(by_path["pi3/model.safetensors"].url,
            "https://huggingface.co/yyfz233/Pi3/resolve/main/model.safetensors");
  EXPECT_EQ(by_path["megaloc/model.safetensors"].url,
            "https://huggingface.co/gberton/MegaLoc/resolve/main/model.safetensors");
  for (const auto& e : entries) {
    EXPECT_EQ(e.url.rfind("https://huggingface.co/", 0), 0u) << e.url;
    // Every row says where its numbers come from, or why they are missing.
    EXPECT_GT(e.source.size(), 20u) << e.path;
  }
}

TEST(WeightsCache, BadManifestRowsAreNamed) {
  const std::string good = "vggt\tvggt-1b/model.safetensors\thttps://h/x\t12\tunknown\t-\tsrc\n";
  EXPECT_EQ(sfm::ParseWeightsManifest("# c\n\n" + good, "m").size(), 1u);
  auto message = [](const std::string& text) {
    try {
      sfm::ParseWeightsManifest(text, "m.tsv");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("# c\nvggt\tp\thttps://h/x\t12\n").find("m.tsv:2: expected 7"),
            std::string::npos);
  EXPECT_NE(message("a\tp\thttps://h/x\tbig\tunknown\t-\ts\n").find("size 'big'"),
            std::string::npos);
  EXPECT_NE(message("a\tp\thttps://h/x\t1\tABC\t-\ts\n").find("sha256 'ABC'"), std::string::npos);
  EXPECT_NE(message("a\t/etc/p\thttps://h/x\t1\tunknown\t-\ts\n").find("inside the cache"),
            std::string::npos);
  EXPECT_NE(message("a\t../p\thttps://h/x\t1\tunknown\t-\ts\n").find("inside the cache"),
            std::string::npos);
  EXPECT_NE(message("a\tp\tftp://h/x\t1\tunknown\t-\ts\n").find("not http"), std::string::npos);
  EXPECT_NE(message("a\tp\thttps://h/x\t1\tunknown\t\ts\n").find("field 6 is empty"),
            std::string::npos);
  EXPECT_NE(message(good + good).find("listed twice"), std::string::npos);
  EXPECT_NE(message("").find("no error"), std::string::npos);
}

TEST(WeightsCache, ChecksTellMissingPartialWrongAndVerifiedApart) {
  TempDirectory tmp;
  const std::string data = "0123456789abcdef";
  sfm::WeightsEntry e;
  e.model = "vggt";
  e.path = "vggt-1b/model.safetensors";
  e.size = static_cast<int64_t>(data.size());
  e.sha256 = sfm::Sha256Hex(data.data(), data.size());
  const std::string cache = tmp.path().string();
  const fs::path file = tmp.path() / e.path;
  EXPECT_EQ(sfm::CheckCachedWeights(e, cache, true).state, sfm::WeightsState::kMissing);
  WriteBytes(file.string() + ".part", data.substr(0, 5));
  auto c = sfm::CheckCachedWeights(e, cache, true);
  EXPECT_EQ(c.state, sfm::WeightsState::kPartial);
  EXPECT_EQ(c.bytes, 5);
  EXPECT_FALSE(c.Usable());
  WriteBytes(file, data.substr(0, 10));
  EXPECT_EQ(sfm::CheckCachedWeights(e, cache, false).state, sfm::WeightsState::kWrongSize);
  WriteBytes(file, "0123456789abcdeX");
  EXPECT_EQ(sfm::CheckCachedWeights(e, cache, false).state,
            sfm::WeightsState::kSizeMatches);  // size alone cannot tell
  c = sfm::CheckCachedWeights(e, cache, true);
  EXPECT_EQ(c.state, sfm::WeightsState::kHashMismatch);
  EXPECT_NE(c.Describe().find("corrupt"), std::string::npos);
  WriteBytes(file, data);
  c = sfm::CheckCachedWeights(e, cache, true);
  EXPECT_EQ(c.state, sfm::WeightsState::kVerified);
  EXPECT_TRUE(c.Usable());
  // Without a published hash nothing is ever "verified"; the computed one is shown.
  sfm::WeightsEntry no_hash = e;
  no_hash.sha256.clear();
  c = sfm::CheckCachedWeights(no_hash, cache, true);
  EXPECT_EQ(c.state, sfm::WeightsState::kSizeMatches);
  EXPECT_NE(c.Describe().find("NOT verified"), std::string::npos) << c.Describe();
  EXPECT_NE(c.Describe().find(e.sha256), std::string::npos) << c.Describe();
  no_hash.size = -1;
  c = sfm::CheckCachedWeights(no_hash, cache, false);
  EXPECT_EQ(c.state, sfm::WeightsState::kUnchecked);
  EXPECT_TRUE(c.Usable());
  EXPECT_EQ(c.Describe().find("verified ("), std::string::npos) << c.Describe();
  fs::remove(file);
  fs::create_directories(file);
  EXPECT_EQ(sfm::CheckCachedWeights(e, cache, false).state, sfm::WeightsState::kNotAFile);
}

TEST(WeightsCache, FormatBytesUsesTheHubsDecimalUnits) {
  EXPECT_EQ(sfm::FormatBytes(512), "512 bytes");
  EXPECT_EQ(sfm::FormatBytes(7405976), "7.41 MB");
  EXPECT_EQ(sfm::FormatBytes(5026150064), "5.03 GB");
  EXPECT_EQ(sfm::FormatBytes(914558212), "915 MB");
  EXPECT_EQ(sfm::FormatBytes(999999), "1.00 MB");
}

// ---------------------------------------------------------------------------------------------
// tools/download-weights.sh against the local server.

TEST_F(Download, FetchesVerifiesAndGthSfmThenUsesTheCache) {
  std::string out;
  ASSERT_EQ(Fetch(GoodManifest(), &out), 0) << out;
  EXPECT_EQ(ReadBytes(cached()), weights_);
  EXPECT_EQ(Tree(cache()), (std::set<std::string>{"vggt-1b", "vggt-1b/model.safetensors"}));
  EXPECT_NE(out.find("vggt-1b/model.safetensors: verified (7.41 MB, sha256 " + sha_ + ")"),
            std::string::npos)
      << out;
  EXPECT_EQ(server_.Ranges(), std::vector<std::string>{""});
  // Run again: already there, checked, not fetched again.
  ASSERT_EQ(Fetch(GoodManifest(), &out), 0) << out;
  EXPECT_NE(out.find("verified"), std::string::npos) << out;
  EXPECT_EQ(server_.Ranges().size(), 1u);
  // gth-sfm finds it there by default (the tiny model needs its own config).
  fs::create_directories(tmp_.path() / "images");
  for (const char* name : {"templeSR0001.png", "templeSR0002.png"})
    fs::copy_file(SourcePath(std::string("data/examples/templeSparseRing/images/") + name),
                  tmp_.path() / "images" / name);
  const fs::path run = tmp_.path() / "run";
  ASSERT_EQ(RunCommand(CleanEnv(home()) + "GTH_WEIGHTS='" + cache().string() + "' " +
                           BinPath("gth-sfm") + " " + (tmp_.path() / "images").string() + " -o " +
                           run.string() + " --config " + DataPath("fixtures/vggt_tiny.json") +
                           " --max-points 500 --threads 2 -q",
                       &out),
            0)
      << out;
  EXPECT_TRUE(fs::is_regular_file(run / "sparse/0/images.bin"));
}

TEST_F(Download, ResumesAfterTheTransferIsCutOff) {
  const size_t cut = weights_.size() * 2 / 5;
  server_.CutNext(1, cut);
  std::string out;
  EXPECT_EQ(Fetch(GoodManifest(), &out), 3) << out;
  EXPECT_FALSE(fs::exists(cached()));
  ASSERT_TRUE(fs::exists(cached().string() + ".part"));
  EXPECT_EQ(fs::file_size(cached().string() + ".part"), cut);
  EXPECT_NE(out.find("is kept: rerun the same command to resume"), std::string::npos) << out;
  EXPECT_EQ(CountLines(ErrorPart(out)), 1) << out;
  // The same command again continues from the byte it stopped at.
  ASSERT_EQ(Fetch(GoodManifest(), &out), 0) << out;
  EXPECT_EQ(server_.Ranges(), (std::vector<std::string>{"", "bytes=" + std::to_string(cut) + "-"}));
  EXPECT_EQ(Sha256sum(cached()), sha_);
  EXPECT_FALSE(fs::exists(cached().string() + ".part"));
  EXPECT_NE(out.find("verified"), std::string::npos) << out;
}

TEST_F(Download, ResumesWithinOneRunByDefaultWithCurlAndWget) {
  for (const char* downloader : {"curl", "wget"}) {
    SCOPED_TRACE(downloader);
    if (RunCommand(std::string("command -v ") + downloader) != 0) {
      std::printf("%s is not installed: its half of this test is skipped\n", downloader);
      continue;
    }
    fs::remove_all(cache());
    const size_t before = server_.Ranges().size();
    server_.CutNext(1, 123457);
    std::string out;
    ASSERT_EQ(Fetch(GoodManifest(), &out, std::string("GTH_DOWNLOADER=") + downloader + " "), 0)
        << out;
    EXPECT_NE(out.find("resuming (attempt 2 of 3)"), std::string::npos) << out;
    const auto ranges = server_.Ranges();
    ASSERT_EQ(ranges.size(), before + 2);
    EXPECT_EQ(ranges.back(), "bytes=123457-");
    EXPECT_EQ(Sha256sum(cached()), sha_);
  }
}

TEST_F(Download, ResumesAPartialFileLeftByAnEarlierRun) {
  WriteBytes(cached().string() + ".part", weights_.substr(0, 1000000));
  std::string out;
  ASSERT_EQ(Fetch(GoodManifest(), &out), 0) << out;
  EXPECT_EQ(server_.Ranges(), std::vector<std::string>{"bytes=1000000-"});
  EXPECT_EQ(ReadBytes(cached()), weights_);
  // A .part that is already complete (the rename was interrupted): the server answers 416.
  fs::rename(cached(), cached().string() + ".part");
  ASSERT_EQ(Fetch(GoodManifest(), &out), 0) << out;
  EXPECT_EQ(server_.Ranges().back(), "bytes=" + std::to_string(weights_.size()) + "-");
  EXPECT_EQ(ReadBytes(cached()), weights_);
}

TEST_F(Download, AServerThatCannotResumeStartsOverFromZero) {
  server_.IgnoreRange();
  WriteBytes(cached().string() + ".part", weights_.substr(0, 1000));
  std::string out;
  ASSERT_EQ(Fetch(GoodManifest(), &out), 0) << out;
  EXPECT_NE(out.find("cannot resume; starting again from zero"), std::string::npos) << out;
  EXPECT_EQ(ReadBytes(cached()), weights_);
}

TEST_F(Download, ChecksumMismatchIsNamedAndTheBadFileDeleted) {
  const std::string wrong(64, 'a');
  std::string out;
  EXPECT_EQ(Fetch(Manifest(std::to_string(weights_.size()), wrong), &out), 5) << out;
  EXPECT_NE(
      out.find("download-weights.sh: error: vggt-1b/model.safetensors: sha256 mismatch: got " +
               sha_ + ", the manifest says " + wrong),
      std::string::npos)
      << out;
  EXPECT_NE(out.find("was deleted"), std::string::npos) << out;
  EXPECT_EQ(Tree(cache()), std::set<std::string>{});  // nothing left, not even the folders it made
  // Wrong size: caught before hashing.
  EXPECT_EQ(Fetch(Manifest("123", sha_), &out), 5) << out;
  EXPECT_NE(
      out.find("wrong size: " + std::to_string(weights_.size()) + " bytes, the manifest says 123"),
      std::string::npos)
      << out;
  EXPECT_EQ(Tree(cache()), std::set<std::string>{});
  // A corrupt copy already in the cache is detected and fetched again.
  std::string bad = weights_;
  bad[bad.size() / 2] ^= 1;
  WriteBytes(cached(), bad);
  ASSERT_EQ(Fetch(GoodManifest(), &out), 0) << out;
  EXPECT_NE(out.find("the cached copy is corrupt"), std::string::npos) << out;
  EXPECT_EQ(ReadBytes(cached()), weights_);
}

TEST_F(Download, Http404WritesNothing) {
  std::string out;
  EXPECT_EQ(
      Fetch(Manifest("unknown", "unknown", "facebook/VGGT-1B/resolve/main/nope.safetensors"), &out),
      4)
      << out;
  EXPECT_NE(
      out.find("download-weights.sh: error: HTTP 404 for " + server_.Base() +
               "facebook/VGGT-1B/resolve/main/nope.safetensors: the file is not on the server"),
      std::string::npos)
      << out;
  EXPECT_NE(out.find("nothing was written"), std::string::npos) << out;
  EXPECT_EQ(CountLines(ErrorPart(out)), 1) << out;
  EXPECT_FALSE(fs::exists(cache()));
}

TEST_F(Download, NoNetworkIsOneClearLine) {
  // A port nobody listens on: bind one, note it, close it.
  int port = 0;
  {
    TestServer closed;
    port = std::stoi(closed.Base().substr(std::string("http://127.0.0.1:").size()));
  }
  std::string out;
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(Fetch(GoodManifest(), &out, "GTH_DOWNLOAD_ATTEMPTS=1 ",
                  "http://127.0.0.1:" + std::to_string(port) + "/"),
            3)
      << out;
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 10.0);
  const std::string error = ErrorPart(out);
  EXPECT_EQ(error.rfind("download-weights.sh: error: cannot reach 127.0.0.1:" +
                            std::to_string(port) + ": check your connection or proxy",
                        0),
            0u)
      << out;
  EXPECT_NE(error.find("nothing was written"), std::string::npos) << out;
  EXPECT_EQ(CountLines(error), 1) << out;
  EXPECT_FALSE(fs::exists(cache()));
}

TEST_F(Download, AFileWithoutAPublishedHashIsNeverCalledVerified) {
  std::string out;
  ASSERT_EQ(Fetch(Manifest("unknown", "unknown"), &out), 0) << out;
  EXPECT_EQ(ReadBytes(cached()), weights_);
  EXPECT_NE(out.find("NOT verified: no published sha256 in the manifest (the size matches what the "
                     "server announced)"),
            std::string::npos)
      << out;
  EXPECT_NE(out.find("sha256 " + sha_ + " -- compare with 'SHA256' on https://huggingface.co/"),
            std::string::npos)
      << out;
  EXPECT_EQ(out.find(": verified"), std::string::npos) << out;
  // Already present: not fetched again, and still not "verified".
  ASSERT_EQ(Fetch(Manifest("unknown", "unknown"), &out), 0) << out;
  EXPECT_NE(out.find("already in"), std::string::npos) << out;
  EXPECT_EQ(server_.Ranges().size(), 1u);
}

TEST_F(Download, UsageErrorsExitTwo) {
  std::string out;
  const std::string script = CleanEnv(home()) + "bash " + SourcePath("tools/download-weights.sh");
  EXPECT_EQ(RunCommand(script, &out), 2) << out;
  EXPECT_NE(out.find("name a model to fetch: vggt pi3 megaloc (or all)"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(script + " vggtt", &out), 2) << out;
  EXPECT_NE(out.find("unknown model 'vggtt' (known: vggt pi3 megaloc, or all)"), std::string::npos)
      << out;
  EXPECT_EQ(RunCommand(script + " vggt --frobnicate", &out), 2) << out;
  EXPECT_EQ(RunCommand(script + " vggt --url-base ftp://x/", &out), 2) << out;
  EXPECT_EQ(RunCommand(script + " --help", &out), 0) << out;
  EXPECT_NE(out.find("--url-base"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(script + " --list", &out), 0) << out;
  EXPECT_NE(out.find("https://huggingface.co/gberton/MegaLoc/resolve/main/model.safetensors"),
            std::string::npos)
      << out;
  EXPECT_FALSE(fs::exists(home() / ".cache"));
}

// ---------------------------------------------------------------------------------------------
// gth-sfm doctor, and gth-sfm's first run.

class FirstRun : public Download {
 protected:
  int Doctor(const std::string& env, const std::string& args, std::string* out) {
    return RunCommand(CleanEnv(home()) + env + BinPath("gth-sfm") + " doctor " + args, out);
  }
};

TEST_F(FirstRun, DoctorOnThisMachineWithNoWeights) {
  std::string out;
  EXPECT_EQ(Doctor("", "", &out), 1) << out;
  // CPU features as /proc/cpuinfo has them.
  std::ifstream cpuinfo("/proc/cpuinfo");
  std::string line, flags;
  while (std::getline(cpuinfo, line) && flags.empty())
    if (line.rfind("flags", 0) == 0) flags = " " + line.substr(line.find(':') + 1) + " ";
  for (const std::string f : {"avx2", "fma", "avx512f", "avx512_bf16"})
    EXPECT_NE(out.find(f + (flags.find(" " + f + " ") != std::string::npos ? " yes" : " no")),
              std::string::npos)
        << f << "\n"
        << out;
  EXPECT_NE(out.find("threads      " + std::to_string(sysconf(_SC_NPROCESSORS_ONLN)) + " "),
            std::string::npos)
      << out;
  EXPECT_NE(out.find("GEMM         oneDNN "), std::string::npos) << out;
  EXPECT_NE(out.find("cache " + (home() / ".cache/gth-sfm").string() + " (default"),
            std::string::npos)
      << out;
  EXPECT_NE(out.find("manifest " + SourcePath("tools/weights-manifest.tsv")), std::string::npos)
      << out;
  EXPECT_NE(LineWith(out, "  vggt-1b/model.safetensors ").find(" missing ("), std::string::npos)
      << out;
  EXPECT_NE(
      out.find("missing for the main command:\n  vggt-1b/model.safetensors (needed by gth-sfm): "),
      std::string::npos)
      << out;
  EXPECT_NE(out.find("tools/download-weights.sh vggt\n"), std::string::npos) << out;
  EXPECT_NE(out.find("NOT READY"), std::string::npos) << out;
  std::string colmap;
  if (RunCommand("colmap -h", &colmap) == 0) {
    const std::string first = colmap.substr(0, colmap.find('\n'));
    EXPECT_NE(out.find("COLMAP       "), std::string::npos) << out;
    EXPECT_NE(out.find(first), std::string::npos) << out;
  }
  EXPECT_FALSE(fs::exists(home() / ".cache"));  // looking creates nothing
  EXPECT_EQ(Doctor("", "--frobnicate", &out), 2) << out;
}

TEST_F(FirstRun, DoctorVerifiesAFakeCache) {
  const std::string env =
      "GTH_WEIGHTS='" + cache().string() + "' GTH_WEIGHTS_MANIFEST='" + GoodManifest() + "' ";
  WriteBytes(cached(), weights_);
  std::string out;
  EXPECT_EQ(Doctor(env, "", &out), 0) << out;
  EXPECT_NE(out.find("vggt-1b/model.safetensors  present, size matches (7.41 MB); sha256 not "
                     "checked (use --verify)"),
            std::string::npos)
      << out;
  EXPECT_NE(out.find("ready: gth-sfm has what it needs"), std::string::npos) << out;
  EXPECT_EQ(Doctor(env, "--verify", &out), 0) << out;
  EXPECT_NE(out.find("vggt-1b/model.safetensors  verified (7.41 MB, sha256 " + sha_ + ")"),
            std::string::npos)
      << out;
  // One flipped bit: only the hash sees it.
  std::string bad = weights_;
  bad[12345] ^= 4;
  WriteBytes(cached(), bad);
  EXPECT_EQ(Doctor(env, "", &out), 0) << out;
  EXPECT_EQ(Doctor(env, "--verify", &out), 1) << out;
  EXPECT_NE(out.find("vggt-1b/model.safetensors  corrupt: sha256 "), std::string::npos) << out;
  EXPECT_NE(out.find("tools/download-weights.sh vggt --cache " + cache().string() + " --manifest "),
            std::string::npos)
      << out;
  EXPECT_NE(out.find(" --force\n"), std::string::npos) << out;
  // Truncated: the size check sees it without hashing.
  WriteBytes(cached(), weights_.substr(0, 1000));
  EXPECT_EQ(Doctor(env, "", &out), 1) << out;
  EXPECT_NE(
      out.find("wrong size: 1000 bytes, the manifest says " + std::to_string(weights_.size())),
      std::string::npos)
      << out;
  // Without a published hash --verify prints the hash but never says "verified".
  WriteBytes(cached(), weights_);
  const std::string no_hash = "GTH_WEIGHTS='" + cache().string() + "' GTH_WEIGHTS_MANIFEST='" +
                              Manifest("unknown", "unknown") + "' ";
  EXPECT_EQ(Doctor(no_hash, "--verify", &out), 0) << out;
  EXPECT_NE(out.find("NOT verified: the manifest has no published size or sha256; sha256 " + sha_),
            std::string::npos)
      << out;
}

TEST_F(FirstRun, MainCommandWithNoWeightsAnywhereFailsFastAndLeavesNothing) {
  fs::create_directories(tmp_.path() / "work");
  fs::create_directories(tmp_.path() / "images");
  fs::copy_file(SourcePath("data/examples/templeSparseRing/images/templeSR0001.png"),
                tmp_.path() / "images/templeSR0001.png");
  const std::set<std::string> before = Tree(tmp_.path());
  std::string out;
  // Wall time includes loading ~140 shared libraries, which a loaded machine (other builds, ctest
  // -j) can stretch past a second on its own: the best of three runs is what the program costs.
  double seconds = 1e9;
  for (int run = 0; run < 3 && seconds >= 1.0; ++run) {
    const auto t0 = std::chrono::steady_clock::now();
    const int rc = RunCommand("cd '" + (tmp_.path() / "work").string() + "' && " +
                                  CleanEnv(home()) + BinPath("gth-sfm") + " ../images -o out",
                              &out);
    seconds = std::min(
        seconds, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    EXPECT_EQ(rc, 1) << out;
  }
  EXPECT_LT(seconds, 1.0 * testing::TimeScale());
  EXPECT_EQ(CountLines(out), 1) << out;
  EXPECT_EQ(out.rfind("gth-sfm: error: no VGGT-1B weights given and none in " +
                          (home() / ".cache/gth-sfm/vggt-1b/").string() + "; fetch them (about ",
                      0),
            0u)
      << out;
  EXPECT_NE(
      out.find(" with:  " + SourcePath("tools/download-weights.sh") + " vggt   (or pass --weights"),
      std::string::npos)
      << out;
  EXPECT_EQ(Tree(tmp_.path()), before);  // no output, no staging folder, no cache folder
}

TEST_F(FirstRun, CachedWeightsAreCheckedAndWeightsOverrides) {
  fs::create_directories(tmp_.path() / "images");
  fs::copy_file(SourcePath("data/examples/templeSparseRing/images/templeSR0001.png"),
                tmp_.path() / "images/templeSR0001.png");
  const std::string env =
      "GTH_WEIGHTS='" + cache().string() + "' GTH_WEIGHTS_MANIFEST='" + GoodManifest() + "' ";
  const std::string sfm =
      CleanEnv(home()) + env + BinPath("gth-sfm") + " " + (tmp_.path() / "images").string() +
      " --config " + DataPath("fixtures/vggt_tiny.json") + " --max-points 100 --threads 2 -q -o ";
  std::string out;
  // An interrupted download: say so, and how to resume it.
  WriteBytes(cached().string() + ".part", weights_.substr(0, 2000000));
  EXPECT_EQ(RunCommand(sfm + (tmp_.path() / "a").string(), &out), 1) << out;
  EXPECT_NE(out.find("holds only an interrupted download (model.safetensors.part, 2.00 MB of 7.41 "
                     "MB); resume it with:  " +
                     SourcePath("tools/download-weights.sh") + " vggt --cache "),
            std::string::npos)
      << out;
  // A truncated file where the manifest knows the size: named, with the command that replaces it.
  WriteBytes(cached(), weights_.substr(0, 2000000));
  EXPECT_EQ(RunCommand(sfm + (tmp_.path() / "b").string(), &out), 1) << out;
  EXPECT_NE(
      out.find("VGGT-1B weights " + cached().string() +
               ": wrong size: 2000000 bytes, the manifest says " + std::to_string(weights_.size())),
      std::string::npos)
      << out;
  EXPECT_NE(out.find("--force"), std::string::npos) << out;
  // --weights overrides the cache entirely.
  EXPECT_EQ(RunCommand(sfm + (tmp_.path() / "c").string() + " --weights " +
                           DataPath("fixtures/vggt_tiny.safetensors"),
                       &out),
            0)
      << out;
  EXPECT_FALSE(fs::exists(tmp_.path() / "a"));
  EXPECT_FALSE(fs::exists(tmp_.path() / "b"));
  EXPECT_TRUE(fs::exists(tmp_.path() / "c/report.json"));
}

TEST(GthSfmVersion, PrintsTheProjectVersion) {
  std::string out;
  EXPECT_EQ(RunCommand(BinPath("gth-sfm") + " --version", &out), 0) << out;
  EXPECT_EQ(out.rfind("gth-sfm 0.", 0), 0u) << out;
}

}  // namespace
}  // namespace gth
