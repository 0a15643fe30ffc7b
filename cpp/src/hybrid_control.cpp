#include "ephc/hybrid_control.h"

#include "ephc/error.h"

namespace ephc {

ControlMode parse_mode(const std::string& name) {
  if (name == "paper") return ControlMode::paper;
  if (name == "ehtm") return ControlMode::ehtm;
  throw InputError("mode", -1, "mode = '" + name + "' is unknown: must be 'paper' or 'ehtm'");
}

const char* mode_name(ControlMode mode) { return mode == ControlMode::paper ? "paper" : "ehtm"; }

}  // namespace ephc
