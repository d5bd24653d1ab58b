// A shortfall is a ratchet, not a skip: a test whose target is not met yet
// asserts the level reached today, within a stated margin, so a regression
// fails; it prints today's figure and the target beside what it measured.
#pragma once

#include <gtest/gtest.h>

#include <cstdio>
#include <string>

namespace penumbra::test {

/// For a figure where more is better: asserts got >= margin * today
/// (margin < 1, e.g. 0.9) and prints "[ ratchet  ] WHAT: got G, today T,
/// target X"; once got reaches the target it says the target should be
/// asserted instead.
inline void ratchet_at_least(const std::string& what, double got, double today, double margin, double target) {
  std::printf("[ ratchet  ] %s: got %.4g, today %.4g (asserted >= %.4g), target %.4g%s\n", what.c_str(), got, today,
              margin * today, target, got >= target ? ": target reached, assert it instead" : "");
  EXPECT_GE(got, margin * today) << what << ": below today's level " << today << " (target " << target << ")";
}

/// For a figure where less is better: asserts got <= margin * today
/// (margin > 1, e.g. 1.1), printed the same way.
inline void ratchet_at_most(const std::string& what, double got, double today, double margin, double target) {
  std::printf("[ ratchet  ] %s: got %.4g, today %.4g (asserted <= %.4g), target %.4g%s\n", what.c_str(), got, today,
              margin * today, target, got <= target ? ": target reached, assert it instead" : "");
  EXPECT_LE(got, margin * today) << what << ": above today's level " << today << " (target " << target << ")";
}

}  // namespace penumbra::test
