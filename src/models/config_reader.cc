#include "models/config_reader.h"

#include <cmath>

#include "core/log.h"

namespace gth::models {

ConfigReader::ConfigReader(const std::string& text,
                           std::string label,
                           const std::string& model,
                           std::set<std::string>* declared)
    : json_(nlohmann::json::parse(text, nullptr, false)),
      label_(std::move(label)),
      declared_(declared) {
  GTH_USER_CHECK(!json_.is_discarded() && json_.is_object()) << label_ << ": not a JSON object";
  if (json_.contains("model"))
    GTH_USER_CHECK(json_["model"] == model)
        << label_ << ": config is for model " << json_["model"].dump() << ", expected \"" << model
        << "\"";
}

const nlohmann::json* ConfigReader::Section(const std::string& section) const {
  if (section.empty()) return &json_;
  auto it = json_.find(section);
  if (it == json_.end()) return nullptr;
  GTH_USER_CHECK(it->is_object()) << label_ << ": '" << section << "' is not an object";
  return &*it;
}

void ConfigReader::ReadMlpRatio(const std::string& section, int embed, int* hidden) const {
  double ratio = 0;
  if (!Read(section, "mlp_ratio", &ratio)) return;
  GTH_USER_CHECK(ratio > 0) << label_ << ": " << section << ".mlp_ratio must be positive";
  *hidden = static_cast<int>(std::lround(embed * ratio));
}

void ConfigReader::RequireIfPresent(const std::string& section,
                                    const char* key,
                                    const nlohmann::json& supported) const {
  const nlohmann::json* s = Section(section);
  if (!s || !s->contains(key)) return;
  GTH_USER_CHECK((*s)[key] == supported)
      << label_ << ": only " << key << "=" << supported.dump() << " is supported";
}

void ConfigReader::LogUnknownKeys(const std::set<std::string>& known) const {
  for (auto it = json_.begin(); it != json_.end(); ++it)
    if (!known.count(it.key()))
      GTH_LOG(kDebug) << label_ << ": ignoring config key '" << it.key() << "'";
}

int WeightShapes::Dim(const std::string& name, int rank, int index) const {
  return static_cast<int>(RequireShape(source_, name, rank)[index]);
}

bool WeightShapes::Has(const std::string& name) const {
  Shape shape;
  return source_.Find(name, &shape);
}

int WeightShapes::CountBlocks(const std::string& prefix) const {
  int n = 0;
  while (Has(prefix + std::to_string(n) + ".norm1.weight")) ++n;
  return n;
}

int WeightShapes::PosEmbedGrid(const std::string& name) const {
  const Shape pe = RequireShape(source_, name, 3);
  int64_t grid = 0;
  while ((grid + 1) * (grid + 1) <= pe[1] - 1) ++grid;
  GTH_USER_CHECK(grid * grid == pe[1] - 1)
      << source_.label() << ": " << name << " length " << pe[1] << " is not 1 + a square grid";
  return static_cast<int>(grid);
}

void WeightShapes::Agree(const std::string& key, double from_config, double from_weights) const {
  GTH_USER_CHECK(!declared_.count(key) || from_config == from_weights)
      << source_.label() << ": the config says " << key << " = " << from_config
      << " but the weights have " << from_weights
      << " (config and weights belong to different models)";
}

}  // namespace gth::models
