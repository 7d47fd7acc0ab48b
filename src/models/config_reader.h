// The one reader of the model configuration files (VGGT, Pi3, MegaLoc) and of the widths their
// checkpoints imply. A config file is a JSON object whose optional "model" field names the model
// and whose sections hold the values the weights cannot tell (head counts, eps, RoPE base, layer
// indices); the widths and depths are then taken from the tensor shapes (WeightShapes), and a
// value the file stated must agree with them.
#pragma once

#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "core/check.h"
#include "models/weights.h"

namespace gth::models {

class ConfigReader {
 public:
  // Parses `text`; throws gth::Error naming `label` unless it is a JSON object whose optional
  // "model" field equals `model`. The keys read are recorded in *declared ("<section>.<key>", or
  // "<key>" at the top level), so that a config can tell the values a file stated from defaults.
  ConfigReader(const std::string& text,
               std::string label,
               const std::string& model,
               std::set<std::string>* declared);

  const std::string& label() const { return label_; }
  // Whether the top level has `key`.
  bool Has(const std::string& key) const { return json_.contains(key); }
  // Whether `section` is present ("" is the top level); a section that is not an object is an
  // error.
  bool HasSection(const std::string& section) const { return Section(section) != nullptr; }

  // Reads section.key into *out when present; a type mismatch is an error naming the key.
  template <typename T>
  bool Read(const std::string& section, const char* key, T* out) const {
    const nlohmann::json* s = Section(section);
    if (!s) return false;
    auto it = s->find(key);
    if (it == s->end()) return false;
    const std::string full = section.empty() ? std::string(key) : section + "." + key;
    try {
      *out = it->template get<T>();
    } catch (const nlohmann::json::exception&) {
      GTH_FAIL() << label_ << ": key '" << full << "' has the wrong type";
    }
    declared_->insert(full);
    return true;
  }
  // section.mlp_ratio, when present: *hidden = round(embed * ratio) (the ratio must be positive).
  void ReadMlpRatio(const std::string& section, int embed, int* hidden) const;
  // section.key, when present, must equal `supported` (settings we implement one way only).
  void RequireIfPresent(const std::string& section,
                        const char* key,
                        const nlohmann::json& supported) const;
  // Logs the top-level keys not in `known` (at debug level: files may carry keys we do not need).
  void LogUnknownKeys(const std::set<std::string>& known) const;

 private:
  const nlohmann::json* Section(const std::string& section) const;
  nlohmann::json json_;
  std::string label_;
  std::set<std::string>* declared_;
};

// Widths and depths read off a checkpoint's tensor shapes (the configs' ResolveFromWeights).
class WeightShapes {
 public:
  // `declared`: the keys the config file stated (ConfigReader), which must agree with the weights.
  WeightShapes(const WeightSource& source, const std::set<std::string>& declared)
      : source_(source), declared_(declared) {}

  // Dimension `index` of tensor `name`, which must have `rank` dimensions.
  int Dim(const std::string& name, int rank, int index) const;
  bool Has(const std::string& name) const;
  // Blocks "<prefix>N." present (N = 0, 1, ... while "<prefix>N.norm1.weight" exists).
  int CountBlocks(const std::string& prefix) const;
  // The side G of a learned position embedding [1, 1 + G*G, C] (an error unless square).
  int PosEmbedGrid(const std::string& name) const;
  // A value the config file stated for `key` must equal the weights' (an error naming both).
  void Agree(const std::string& key, double from_config, double from_weights) const;

 private:
  const WeightSource& source_;
  const std::set<std::string>& declared_;
};

// Runs a config's Check(), naming `label` (the file) in its error.
template <typename Config>
void CheckConfig(const Config& config, const std::string& label) {
  try {
    config.Check();
  } catch (const Error& e) {
    GTH_FAIL() << label << ": " << e.what();
  }
}

}  // namespace gth::models
