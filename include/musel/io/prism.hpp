#pragma once
/// PRISM explicit-format export (.tra, .lab, .srew) of a closed-loop chain and of a plant's
/// decision process, so that μ can be cross-checked in PRISM or Storm (docs/synthesis.md).
#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include "musel/automaton/automaton.hpp"
#include "musel/synth/supervisor.hpp"

namespace musel {

/// The text of the explicit files. State i of the automaton is PRISM state i; the sink of
/// docs/theory.md §2 is state num_states(). Labels: "init", "sink", "good" (χ > 0), "bad" (χ < 0).
struct prism_model {
  bool mdp = false;
  std::string tra;            ///< transitions ("n m" / "n c m" header)
  std::string lab;            ///< labels
  std::string srew;           ///< state rewards χ (signed)
  std::string srew_positive;  ///< max(χ, 0), for tools that reject negative rewards
  std::string srew_negative;  ///< max(−χ, 0): on a chain μ = R(positive) − R(negative)
  /// The same model in the PRISM language (one variable s, the state index; reward structure
  /// "chi"; the same labels), which PRISM and Storm both read: `.pm` (dtmc) or `.nm` (mdp).
  std::string language;
  std::size_t states = 0;  ///< including the sink
  std::size_t choices = 0;
  std::size_t transitions = 0;
  /// The decision process's rewards are χ(q) + c·(1 − T(q)) with this c ≥ 0, the least that
  /// makes every one non-negative (PRISM refuses negative state rewards): every choice keeps
  /// the row mass T(q), so the values are μ + c and the optimal policy is μ's. 0 for a chain,
  /// and when χ is already non-negative.
  double reward_shift = 0.0;
  /// Why the rewards of a decision process with negative χ were not shifted (empty when they
  /// were, or needed none): a choice that does not keep its state's mass, where the shift
  /// would change the values.
  std::string unshifted_because;
};

/// The Markov chain of g (its χ and event costs, for example a closed loop) with an absorbing
/// sink: q moves to δ(q, σ) with probability π̃(q, σ) (events to one target merged), to the
/// sink with θ(q) = 1 − T(q); the sink loops with probability 1. Then μ(q) is the value of
/// R=? [ F "sink" ] from q with the χ state rewards. Throws model_error for invalid costs.
///
///     prism_model m = to_prism_dtmc(apply(g, f, convention::redistribute).loop);
prism_model to_prism_dtmc(const automaton& g);

struct prism_mdp_options {
  convention conv = convention::redistribute;
  /// Only the choices with exactly one controllable event enabled (Theorem 4.2's space).
  bool single = false;
  /// Also the choice that disables every controllable event of a state without
  /// uncontrollable events.
  bool allow_deadlock = false;
  /// Most choices one state may have (2^k for k controllable events); more throws.
  std::size_t max_choices = 4096;
};

/// The plant's decision process: at every state one choice per enabled set in the action
/// space of synthesize()'s `optimal` rule, with the closed-loop probabilities that the
/// convention gives, plus the sink. Rmax=? [ F "sink" ] gives μ* + reward_shift (the rewards
/// are shifted to be non-negative; docs/synthesis.md), unless a choice does not keep its
/// state's mass (under redistribute, one that leaves only events of cost 0 enabled): then the
/// rewards stay signed and `unshifted_because` says why. Choices carry the
/// action label "e_<enabled controllable events joined by _>" ("e_" for none, "all" where the
/// state has no controllable event). Throws model_error for invalid costs or too many choices.
prism_model to_prism_mdp(const automaton& plant, const prism_mdp_options& options = {});

/// The same exports written straight to prefix.tra, .lab, .srew, .pm/.nm (and .pos.srew,
/// .neg.srew when `split_rewards`), each atomically and streamed: the rows are generated again
/// for every file instead of kept, so memory stays that of the automaton (a 10^6-state,
/// 32-choice decision process is gigabytes of text). Returns the counts, shift and reason of
/// prism_model with its texts empty; `written` (when given) gets the paths.
prism_model write_prism_dtmc(const automaton& g, const std::filesystem::path& prefix,
                             bool split_rewards = false,
                             std::vector<std::filesystem::path>* written = nullptr);
prism_model write_prism_mdp(const automaton& plant, const prism_mdp_options& options,
                            const std::filesystem::path& prefix, bool split_rewards = false,
                            std::vector<std::filesystem::path>* written = nullptr);

/// Writes prefix.tra, prefix.lab, prefix.srew and prefix.pm (or .nm for an MDP), and
/// prefix.pos.srew, prefix.neg.srew when `split_rewards`, each atomically; returns the paths
/// written.
std::vector<std::filesystem::path> write_prism(const prism_model& m,
                                               const std::filesystem::path& prefix,
                                               bool split_rewards = false);

}  // namespace musel
