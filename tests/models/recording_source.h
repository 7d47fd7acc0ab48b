// A WeightSource that forwards to another and records the name of every tensor a model loads,
// so that tests can check which checkpoint tensors a binding consumed.
#pragma once

#include <set>
#include <string>
#include <vector>

#include "models/weights.h"

namespace gth::models {

class RecordingSource : public WeightSource {
 public:
  explicit RecordingSource(const WeightSource& inner) : inner_(inner) {}
  const std::string& label() const override { return inner_.label(); }
  bool Find(const std::string& name, Shape* shape) const override { return inner_.Find(name, shape); }
  std::vector<std::string> Names() const override { return inner_.Names(); }
  Tensor Load(const std::string& name, const Shape& shape) const override {
    loaded_.insert(name);
    return inner_.Load(name, shape);
  }
  const std::set<std::string>& loaded() const { return loaded_; }

 private:
  const WeightSource& inner_;
  mutable std::set<std::string> loaded_;
};

}  // namespace gth::models
