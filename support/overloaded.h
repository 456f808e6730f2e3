// Overloaded{lambdas...}: one visitor from a lambda per alternative, for std::visit. Used with no
// generic (auto) lambda, so that a variant alternative without its own case fails to compile:
// every op is dispatched explicitly, none falls through.
#pragma once

namespace taxel {

template <class... Cases>
struct Overloaded : Cases... {
  using Cases::operator()...;
};
template <class... Cases>
Overloaded(Cases...) -> Overloaded<Cases...>;

}  // namespace taxel
