#include "hunt/diagnostics.h"

#include <cstdio>
#include <sstream>

#include "core/fs.h"
#include "core/svg.h"

namespace gth::hunt {

nlohmann::json DecisionsToJson(const std::vector<LayerDecision>& decisions) {
  nlohmann::json layers = nlohmann::json::array();
  for (size_t g = 0; g < decisions.size(); ++g) {
    const LayerDecision& d = decisions[g];
    nlohmann::json j = {{"layer", g}, {"kind", LayerKindName(d.kind)}, {"keys_per_query", d.keys_per_query}};
    if (d.entropy_ratio >= 0) j["probe_entropy_ratio"] = d.entropy_ratio;
    if (d.has_stats) {
      j["entropy_ratio"] = d.stats.entropy_ratio;
      j["top1_weight"] = d.stats.top1_weight;
      j["top1_frame_mass"] = d.stats.top1_frame_mass;
      j["top5_frame_mass"] = d.stats.top5_frame_mass;
      j["self_frame_mass"] = d.stats.self_frame_mass;
    }
    layers.push_back(j);
  }
  return layers;
}

std::string DecisionsToCsv(const std::vector<LayerDecision>& decisions) {
  std::ostringstream s;
  s << "layer,kind,keys_per_query,probe_entropy_ratio,entropy_ratio,top1_weight,top1_frame_mass,top5_frame_mass,"
       "self_frame_mass\n";
  for (size_t g = 0; g < decisions.size(); ++g) {
    const LayerDecision& d = decisions[g];
    s << g << "," << LayerKindName(d.kind) << "," << d.keys_per_query << ",";
    if (d.entropy_ratio >= 0) s << d.entropy_ratio;
    s << ",";
    if (d.has_stats)
      s << d.stats.entropy_ratio << "," << d.stats.top1_weight << "," << d.stats.top1_frame_mass << ","
        << d.stats.top5_frame_mass << "," << d.stats.self_frame_mass;
    else
      s << ",,,,";
    s << "\n";
  }
  return s.str();
}

std::string DecisionsToSvg(const std::vector<LayerDecision>& decisions, const std::string& title) {
  svg::Series ent = svg::Series::Styled("normalised entropy (Ent/Max)", "#1f77b4", true, true);
  svg::Series top1 = svg::Series::Styled("top-1 attention weight", "#d62728", true, true);
  svg::Series frame1 = svg::Series::Styled("mass on top-1 frame", "#2ca02c", true, true);
  svg::Series frame5 = svg::Series::Styled("mass on top-5 frames", "#ff7f0e", true, true);
  svg::Series kinds = svg::Series::Styled("", "#999999", false, true, 0);
  for (size_t g = 0; g < decisions.size(); ++g) {
    const LayerDecision& d = decisions[g];
    if (d.has_stats) {
      ent.x.push_back(g), ent.y.push_back(d.stats.entropy_ratio);
      top1.x.push_back(g), top1.y.push_back(d.stats.top1_weight);
      frame1.x.push_back(g), frame1.y.push_back(d.stats.top1_frame_mass);
      frame5.x.push_back(g), frame5.y.push_back(d.stats.top5_frame_mass);
    } else if (d.entropy_ratio >= 0) {
      ent.x.push_back(g), ent.y.push_back(d.entropy_ratio);
    }
    kinds.x.push_back(g);
    kinds.y.push_back(0.02);
    kinds.point_labels.push_back(std::string(1, LayerKindName(d.kind)[0]));
  }
  svg::PlotOptions o;
  o.width = 720;
  o.title = title;
  o.x_label = "global layer (letters: l = local, s = strided, f = full anchors, d = dense, m = mean-pool)";
  o.y_label = "ratio";
  o.y_min = 0;
  o.y_max = 1.05;
  return svg::LinePlot({ent, top1, frame1, frame5, kinds}, o);
}

void WriteDiagnostics(const std::string& prefix, const std::vector<LayerDecision>& decisions, const std::string& title) {
  WriteTextFileAtomic(prefix + ".csv", DecisionsToCsv(decisions));
  WriteTextFileAtomic(prefix + ".json", DecisionsToJson(decisions).dump(1) + "\n");
  WriteTextFileAtomic(prefix + ".svg", DecisionsToSvg(decisions, title));
}

}  // namespace gth::hunt
