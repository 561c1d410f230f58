// The libFAUDES .gen reader and writer on small hand-written files: every reading rule of
// shared/corpus/faudes/README.md, the round trip, and the exact error messages.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "musel/error.hpp"
#include "musel/io/gen.hpp"

#include "support/fixtures.hpp"

using namespace musel;
using namespace musel::fixtures;

namespace {

automaton gen(const std::string& text) {
  return parse_gen(text, "t.gen");
}

// The message parse_gen throws for `text`, or "(no error)".
std::string error_of(const std::string& text) {
  return message_of<parse_error>([&] { (void)parse_gen(text, "t.gen"); });
}

std::string event_name(const automaton& g, event_id e) {
  return g.events().name(e);
}

// δ by names; "" when undefined.
std::string next_by_name(const automaton& g, const std::string& from, const std::string& event) {
  auto s = g.find_state(from);
  auto e = g.events().find(event);
  if (!s || !e) return "?";
  state_id t = g.next(*s, *e);
  return t == no_state ? "" : g.state_name(t);
}

std::vector<std::string> controllable(const automaton& g) {
  std::vector<std::string> out;
  for (event_id e : g.alphabet())
    if (g.events().controllable(e)) out.push_back(event_name(g, e));
  return out;
}

std::vector<std::string> alphabet(const automaton& g) {
  std::vector<std::string> out;
  for (event_id e : g.alphabet()) out.push_back(event_name(g, e));
  return out;
}

// The state names as .gen gives them back: an unnamed automaton's state s is libFAUDES's
// index s + 1, which parse_gen names "#(s+1)".
std::vector<std::string> gen_names(const automaton& g) {
  if (g.has_state_names()) return g.state_names();
  std::vector<std::string> out;
  for (state_id s = 0; s < g.num_states(); ++s) out.push_back("#" + std::to_string(s + 1));
  return out;
}

// Same structure: names, transitions, initial state, marking, alphabet, controllability.
void expect_same(const automaton& a, const automaton& b) {
  ASSERT_EQ(a.num_states(), b.num_states());
  ASSERT_EQ(a.num_transitions(), b.num_transitions());
  EXPECT_EQ(a.name(), b.name());
  EXPECT_EQ(gen_names(a), gen_names(b));
  EXPECT_EQ(a.initial(), b.initial());
  EXPECT_EQ(alphabet(a), alphabet(b));
  EXPECT_EQ(controllable(a), controllable(b));
  for (state_id s = 0; s < a.num_states(); ++s) {
    EXPECT_EQ(a.marked(s), b.marked(s));
    auto ra = a.out(s), rb = b.out(s);
    ASSERT_EQ(ra.size(), rb.size());
    for (std::size_t i = 0; i < ra.size(); ++i) {
      EXPECT_EQ(event_name(a, ra[i].event), event_name(b, rb[i].event));
      EXPECT_EQ(ra[i].target, rb[i].target);
    }
  }
}

const std::string simple = R"(<Generator>
"simple machine"
<Alphabet>
"alpha" +C+ "beta" "mue" "lambda" +C+
</Alphabet>
<States>
"idle" "busy" "down"
</States>
<TransRel>
"idle" "alpha" "busy"
"busy" "beta" "idle"
"busy" "mue" "down"
"down" "lambda" "idle"
</TransRel>
<InitStates>
"idle"
</InitStates>
<MarkedStates>
"idle"
</MarkedStates>
</Generator>
)";

}  // namespace

// ---------------------------------------------------------------------------------------
// Reading

TEST(GenRead, SimpleMachine) {
  automaton g = gen(simple);
  EXPECT_EQ(g.name(), "simple machine");
  ASSERT_EQ(g.num_states(), 3u);
  EXPECT_EQ(g.num_transitions(), 4u);
  EXPECT_EQ(g.state_names(), (std::vector<std::string>{"idle", "busy", "down"}));
  EXPECT_EQ(alphabet(g), (std::vector<std::string>{"alpha", "beta", "mue", "lambda"}));
  EXPECT_EQ(controllable(g), (std::vector<std::string>{"alpha", "lambda"}));
  EXPECT_EQ(g.initial(), 0u);
  EXPECT_TRUE(g.marked(0));
  EXPECT_FALSE(g.marked(1));
  EXPECT_FALSE(g.marked(2));
  // Marking comes from <MarkedStates>; χ stays 0.
  EXPECT_EQ(g.chi(0), 0.0);
  EXPECT_EQ(next_by_name(g, "busy", "mue"), "down");
  EXPECT_EQ(next_by_name(g, "idle", "beta"), "");
  EXPECT_FALSE(g.has_costs());
}

TEST(GenRead, BareIntegerIsAStateIndexByPosition) {
  // States "1" "3" "2": the bare 3 is the third state, named "2".
  automaton g = gen(R"(<Generator> "G1"
<Alphabet> "b" "g" "a" </Alphabet>
<States> "1" "3" "2" </States>
<TransRel>
1 "g" 3
3 "a" 2
2 "b" 2
</TransRel>
<InitStates> "1" </InitStates>
<MarkedStates> "1" 3 </MarkedStates>
</Generator>)");
  EXPECT_EQ(next_by_name(g, "1", "g"), "2");
  EXPECT_EQ(next_by_name(g, "2", "a"), "3");
  EXPECT_EQ(next_by_name(g, "3", "b"), "3");
  EXPECT_TRUE(g.marked(*g.find_state("1")));
  EXPECT_TRUE(g.marked(*g.find_state("2")));
  EXPECT_FALSE(g.marked(*g.find_state("3")));
}

TEST(GenRead, ConsecutiveCountsForPositions) {
  // <Consecutive> 1 2 takes positions 1 and 2, so "x" is index 3 and "y" index 4.
  automaton g = gen(R"(<Generator> g
<Alphabet> a </Alphabet>
<States> <Consecutive> 1 2 </Consecutive> x y </States>
<TransRel> 1 a 3  x a 4  y a 2 </TransRel>
<InitStates> 1 </InitStates>
</Generator>)");
  ASSERT_EQ(g.num_states(), 4u);
  EXPECT_EQ(g.state_names(), (std::vector<std::string>{"#1", "#2", "x", "y"}));
  EXPECT_EQ(next_by_name(g, "#1", "a"), "x");
  EXPECT_EQ(next_by_name(g, "x", "a"), "y");
  EXPECT_EQ(next_by_name(g, "y", "a"), "#2");
  EXPECT_EQ(g.num_marked(), 0u);
}

TEST(GenRead, ExplicitIndexSuffix) {
  automaton g = gen(R"(<Generator name="Plant B">
<Alphabet> e1 e2 +C+ </Alphabet>
<States> s0#1 s2#3 s5#5 </States>
<TransRel> s0 e1 s2  3 e2 5  5 e1 1 </TransRel>
<InitStates> s0 </InitStates> <MarkedStates> 5 </MarkedStates>
</Generator>)");
  EXPECT_EQ(g.name(), "Plant B");
  EXPECT_EQ(g.state_names(), (std::vector<std::string>{"s0", "s2", "s5"}));
  EXPECT_EQ(next_by_name(g, "s2", "e2"), "s5");
  EXPECT_EQ(next_by_name(g, "s5", "e1"), "s0");
  EXPECT_TRUE(g.marked(2));
  EXPECT_EQ(controllable(g), (std::vector<std::string>{"e2"}));
}

TEST(GenRead, StatesFollowLibfaudesIndexOrder) {
  // Bare indices declare states out of order; musel's ids follow the index.
  automaton g = gen(R"(<Generator> g <Alphabet> a </Alphabet>
<States> 3 1 2 </States>
<TransRel> 1 a 2  2 a 3 </TransRel> <InitStates> 1 </InitStates> </Generator>)");
  // Anonymous states keep libFAUDES's indices as names, not musel's 0-based ids.
  EXPECT_EQ(g.state_names(), (std::vector<std::string>{"#1", "#2", "#3"}));
  EXPECT_EQ(g.initial(), 0u);
  EXPECT_EQ(g.next(0, 0), 1u);
  EXPECT_EQ(g.next(1, 0), 2u);
}

TEST(GenRead, AnonymousStatesWithGapsAreNamedByIndex) {
  automaton g = gen(R"(<Generator> g <Alphabet> a b </Alphabet>
<States> 1 2 4 </States>
<TransRel> 1 a 2  2 b 4 </TransRel>
<InitStates> 1 </InitStates> <MarkedStates> </MarkedStates> </Generator>)");
  ASSERT_TRUE(g.has_state_names());
  EXPECT_EQ(g.state_names(), (std::vector<std::string>{"#1", "#2", "#4"}));
  EXPECT_EQ(g.num_marked(), 0u);
  EXPECT_EQ(alphabet(g), (std::vector<std::string>{"a", "b"}));
}

TEST(GenRead, ConsecutiveSplitOverLinesWithCrlf) {
  automaton g =
      gen("<Generator>\r\n\"G\"\r\n<Alphabet> \"x-1\" </Alphabet>\r\n"
          "<States>   <Consecutive>    1   \r\n5          \r\n </Consecutive>    "
          "</States>\r\n<TransRel>\r\n1 \"x-1\" 5\r\n</TransRel>\r\n"
          "<InitStates> 1 </InitStates>\r\n<MarkedStates> 5 </MarkedStates>\r\n"
          "</Generator>\r\n");
  EXPECT_EQ(g.num_states(), 5u);
  EXPECT_EQ(g.state_name(4), "#5");
  EXPECT_EQ(g.next(0, 0), 4u);
  EXPECT_TRUE(g.marked(4));
}

TEST(GenRead, NoStatesSectionStatesByName) {
  // States introduced by <TransRel> in order of first appearance; <InitStates> on one line.
  automaton g = gen(R"(<Generator> "process"
<Alphabet> f +o+ r a +C+ </Alphabet>
<TransRel>
F1 f F2
F2 r P1
P1 a F1
</TransRel>
<InitStates> F1 </InitStates>
<MarkedStates> F1 </MarkedStates>
</Generator>)");
  EXPECT_EQ(g.state_names(), (std::vector<std::string>{"F1", "F2", "P1"}));
  EXPECT_EQ(controllable(g), (std::vector<std::string>{"a"}));
  EXPECT_EQ(g.initial(), 0u);
}

TEST(GenRead, NoAlphabetNoStatesShortTags) {
  automaton g = gen(R"(<Generator name="low spec">
<T>
IA a A
A  c IB
IB b IA
</T>
<I>
IA
</I>
</Generator>)");
  EXPECT_EQ(g.name(), "low spec");
  EXPECT_EQ(g.state_names(), (std::vector<std::string>{"IA", "A", "IB"}));
  EXPECT_EQ(alphabet(g), (std::vector<std::string>{"a", "c", "b"}));
  EXPECT_EQ(g.num_marked(), 0u);
  EXPECT_EQ(g.initial(), 0u);
}

TEST(GenRead, IntegerStatesWithoutStatesSection) {
  automaton g = gen(R"(<Generator name="ae">
% short form input
<T>
1 a 22
22 tau 2
2 b 1
</T>
<I> 1 </I>
<M> 22 </M>
</Generator>)");
  // Indices 1, 2, 22: not 1..n, so the states carry their index as name.
  EXPECT_EQ(g.state_names(), (std::vector<std::string>{"#1", "#2", "#22"}));
  EXPECT_EQ(next_by_name(g, "#1", "a"), "#22");
  EXPECT_TRUE(g.marked(*g.find_state("#22")));
}

TEST(GenRead, CommentsEverywhereAndNoFinalNewline) {
  automaton g =
      gen("% before the root tag\n<Generator> % after the tag\n\"c\" % name\n"
          "<Alphabet> % in a section\n\"a\" % after an event\n+C+ </Alphabet>\n"
          "<States> \"p\" % x\n \"q\" </States>\n<TransRel>\n% a line\n\"p\" \"a\" "
          "\"q\" % trailing\n</TransRel>\n<InitStates> \"p\" </InitStates></Generator>");
  EXPECT_EQ(g.name(), "c");
  EXPECT_EQ(g.state_names(), (std::vector<std::string>{"p", "q"}));
  EXPECT_EQ(controllable(g), (std::vector<std::string>{"a"}));
  EXPECT_EQ(g.num_transitions(), 1u);
}

TEST(GenRead, MixedLineEndingsTabsAndBlankLines) {
  automaton g =
      gen("<Generator>\n\"g1\"\n<Alphabet>\n\"a\"\t\"b\"\n</Alphabet>\n<States>\n"
          "\"1\" \"2\"\n</States>\n<TransRel>\n\"1\" \"a\" \"2\"\r\n\r\n\"2\"\t\"b\"\t"
          "\"1\"\n</TransRel>\n<InitStates>\r\n\"1\"\r\n</InitStates>\n"
          "<MarkedStates>\n\"1\" \"2\"\n</MarkedStates>\n</Generator>");
  EXPECT_EQ(g.num_transitions(), 2u);
  EXPECT_EQ(g.num_marked(), 2u);
}

TEST(GenRead, SelfClosingTagsGiveAnEmptyGenerator) {
  automaton g = gen(R"(<Generator>
G1
<Alphabet>
a
</Alphabet>
<States/>
<TransRel/>
<InitStates/>
<MarkedStates/>
</Generator>)");
  EXPECT_EQ(g.name(), "G1");
  EXPECT_EQ(g.num_states(), 0u);
  EXPECT_EQ(g.initial(), no_state);
  EXPECT_EQ(alphabet(g), (std::vector<std::string>{"a"}));
}

TEST(GenRead, NoInitialStateIsFine) {
  automaton g =
      gen("<Generator> g <Alphabet> a </Alphabet> <States> p q </States> "
          "<TransRel> p a q </TransRel> </Generator>");
  EXPECT_EQ(g.initial(), no_state);
  EXPECT_EQ(g.num_states(), 2u);
}

TEST(GenRead, AlphabetEventsWithoutTransitionsStayInTheAlphabet) {
  automaton g =
      gen("<Generator> g <Alphabet> a b f </Alphabet> <States> p </States> "
          "<TransRel> p a p </TransRel> <InitStates> p </InitStates> </Generator>");
  EXPECT_EQ(alphabet(g), (std::vector<std::string>{"a", "b", "f"}));
}

TEST(GenRead, EventAttributes) {
  // +C+ sets, +c+ clears; a hex flag word's bit 0 is controllability; a second option
  // token is skipped; <Controllable/> (XML style) sets it too.
  automaton g = gen(R"(<Generator> g
<Alphabet>
c1 +C+  c2 0x01  c3 0x03  u1 0x02  u2 +c+  c4 +C+ +o+  u3 +o+ +C+  c5 <Controllable/>
u4 <Controllable value="false"/>  c6 <Flags value="0x11"/>  u5 +Cc+
</Alphabet>
<TransRel/>
</Generator>)");
  EXPECT_EQ(controllable(g), (std::vector<std::string>{"c1", "c2", "c3", "c4", "c5", "c6"}));
  EXPECT_EQ(g.alphabet().size(), 11u);
}

TEST(GenRead, TheLastDeclarationOfAnEventCounts) {
  automaton g = gen("<Generator> g <Alphabet> a +C+ b a </Alphabet> <TransRel/> </Generator>");
  EXPECT_EQ(alphabet(g), (std::vector<std::string>{"a", "b"}));
  EXPECT_TRUE(controllable(g).empty());
}

TEST(GenRead, SkippedExtras) {
  // State flag words, <Colors> after states, <Invariant>, <Timing> after transitions and
  // <Clocks> after the sections: a plain read skips them all.
  automaton g = gen(R"(<Generator>
"tc simple machine"
<Alphabet> "alpha" +C+ "beta" </Alphabet>
<States>
"idle" 0x01
"busy" <Invariant> "cBusy" "LT" 10 </Invariant>
"down" <Colors> "c5" </Colors> 0x02 +x+ -1.5 true
</States>
<TransRel>
"idle" "alpha" "busy"
<Timing> <Resets> "cBusy" </Resets> </Timing>
"busy" "beta" "idle" <Timing> <Guard> "cBusy" "GT" 5 </Guard> </Timing>
</TransRel>
<InitStates> "idle" 0x01 </InitStates>
<MarkedStates> "idle" <Colors> "a" </Colors> </MarkedStates>
<Clocks> "cBusy" </Clocks>
<Foo> <InitStates> "down" </InitStates> </Foo>
</Generator>
anything after the generator is not read: <<<)");
  EXPECT_EQ(g.state_names(), (std::vector<std::string>{"idle", "busy", "down"}));
  EXPECT_EQ(g.num_transitions(), 2u);
  EXPECT_EQ(g.initial(), 0u);
  EXPECT_EQ(g.num_marked(), 1u);
}

TEST(GenRead, XmlVariant) {
  automaton g = gen(R"(<?xml version="1.0" encoding="ISO-8859-1"?>
<!-- a comment -->
<Generator name="eventually" ftype="RabinAutomaton">
<Alphabet>
<Event name="ev0"/>
<Event name="ev1"><Controllable/></Event>
</Alphabet>
<StateSet>
<State id="1"/>
<State id="2" name="two"><Marked/></State>
<State id="4">
<Initial/>
</State>
</StateSet>
<TransitionRelation>
<Transition x1="1" event="ev0" x2="2"/>
<Transition x1="two" event="ev1" x2="4"/>
<Transition x1="4" event="ev1" x2="4"/>
</TransitionRelation>
<RabinAcceptance> <R> <State id="1"/> </R> </RabinAcceptance>
</Generator>)");
  EXPECT_EQ(g.name(), "eventually");
  EXPECT_EQ(g.state_names(), (std::vector<std::string>{"#1", "two", "#4"}));
  EXPECT_EQ(g.initial(), 2u);
  EXPECT_TRUE(g.marked(1));
  EXPECT_EQ(g.num_transitions(), 3u);
  EXPECT_EQ(controllable(g), (std::vector<std::string>{"ev1"}));
  EXPECT_EQ(next_by_name(g, "two", "ev1"), "#4");
}

TEST(GenRead, XmlConsecutiveRange) {
  automaton g = gen(R"(<Generator>
<Alphabet> a </Alphabet>
<StateSet> <Consecutive from="1" to="3"/> </StateSet>
<TransitionRelation> <Transition x1="1" event="a" x2="3"/> </TransitionRelation>
</Generator>)");
  EXPECT_EQ(g.num_states(), 3u);
  EXPECT_EQ(g.state_name(2), "#3");
  EXPECT_EQ(g.next(0, 0), 2u);
}

TEST(GenRead, NameAsAttributeOrAbsent) {
  EXPECT_EQ(gen("<Generator name=\"from attribute\"> <TransRel/> </Generator>").name(),
            "from attribute");
  EXPECT_EQ(gen("<Generator name='x'> \"token wins\" <TransRel/> </Generator>").name(),
            "token wins");
  EXPECT_EQ(gen("<Generator> <TransRel/> </Generator>").name(), "");
}

TEST(GenRead, QuotedVersusBareAndEntities) {
  // "1" is a name; bare 1 an index. Character references are decoded.
  automaton g = gen(R"(<Generator> "a &amp; b" <Alphabet> "1" "x&lt;y" </Alphabet>
<States> "p&amp;q" "2" </States>
<TransRel> 1 "1" 2  "2" "x&lt;y" "p&amp;q" </TransRel> </Generator>)");
  EXPECT_EQ(g.name(), "a & b");
  EXPECT_EQ(g.state_names(), (std::vector<std::string>{"p&q", "2"}));
  EXPECT_EQ(alphabet(g), (std::vector<std::string>{"1", "x<y"}));
  EXPECT_EQ(next_by_name(g, "p&q", "1"), "2");
  EXPECT_EQ(next_by_name(g, "2", "x<y"), "p&q");
}

TEST(GenRead, UnquotedNamesWithPunctuation) {
  automaton g =
      gen("<Generator name=\"y\"> <Alphabet> HE[Ack1] p-1 </Alphabet>\r\n<States> "
          "S5---C[P=0,Q=0] S6 </States>\r\n<TransRel> S5---C[P=0,Q=0] HE[Ack1] S6 "
          "</TransRel>\r\n</Generator>");
  EXPECT_EQ(g.state_name(0), "S5---C[P=0,Q=0]");
  EXPECT_EQ(next_by_name(g, "S5---C[P=0,Q=0]", "HE[Ack1]"), "S6");
}

TEST(GenRead, DuplicateTransitionCountsOnce) {
  automaton g =
      gen("<Generator> g <Alphabet> a </Alphabet> <States> p q </States> <TransRel> "
          "p a q p a q </TransRel> </Generator>");
  EXPECT_EQ(g.num_transitions(), 1u);
}

TEST(GenRead, EmptyNameInStatesIsAnAnonymousState) {
  // libFAUDES: "" and "#k" in <States> declare states without a name.
  automaton g =
      gen("<Generator> g <Alphabet> a </Alphabet> <States> x \"\" y </States> "
          "<TransRel> x a 2 </TransRel> </Generator>");
  EXPECT_EQ(g.state_names(), (std::vector<std::string>{"x", "#2", "y"}));
  automaton h =
      gen("<Generator> g <Alphabet> a </Alphabet> <States> x#1 #4 </States> "
          "<TransRel> x a 4 </TransRel> </Generator>");
  EXPECT_EQ(h.state_names(), (std::vector<std::string>{"x", "#4"}));
}

TEST(GenRead, LargeFileIsReadInOnePass) {
  // 20000 states on a ring, 40000 transitions: linear work, no quadratic lookups.
  std::ostringstream s;
  s << "<Generator> ring <Alphabet> a b </Alphabet> <States> <Consecutive> 1 20000 "
       "</Consecutive> </States> <TransRel>\n";
  for (int i = 1; i <= 20000; ++i)
    s << i << " a " << (i % 20000) + 1 << "\n" << i << " b " << i << "\n";
  s << "</TransRel> <InitStates> 1 </InitStates> <MarkedStates> <Consecutive> 1 20000 "
       "</Consecutive> </MarkedStates> </Generator>";
  automaton g = gen(s.str());
  EXPECT_EQ(g.num_states(), 20000u);
  EXPECT_EQ(g.num_transitions(), 40000u);
  EXPECT_EQ(g.num_marked(), 20000u);
  EXPECT_EQ(g.next(19999, 0), 0u);
}

TEST(GenRead, ReadGenFromFile) {
  const auto path = scratch_dir() / "read.gen";
  {
    std::ofstream out(path, std::ios::binary);
    out << simple;
  }
  automaton g = read_gen(path.string());
  EXPECT_EQ(g.num_states(), 3u);
  std::filesystem::remove(path);
  try {
    (void)read_gen("/nonexistent/dir/x.gen");
    FAIL() << "expected parse_error";
  } catch (const parse_error& e) {
    EXPECT_EQ(std::string(e.what()),
              "/nonexistent/dir/x.gen: cannot open the .gen file: No such file or directory");
  }
}

// ---------------------------------------------------------------------------------------
// What musel's model cannot hold: nondeterminism, several initial states

TEST(GenErrors, Nondeterministic) {
  EXPECT_EQ(error_of(R"(<Generator> "G"
<Alphabet> "a" "b" </Alphabet>
<States> "s1" "s3" "s4" </States>
<TransRel>
"s3" "a" "s1"
"s3" "b" "s1"
"s3" "a" "s4"
</TransRel>
<InitStates> "s1" </InitStates>
</Generator>)"),
            "t.gen:7:1: nondeterministic: state 's3' has two transitions on event 'a' (to 's1' "
            "and to 's4'); musel needs deterministic automata");
}

TEST(GenErrors, NondeterministicAnonymousStates) {
  EXPECT_EQ(error_of("<Generator> <T>\n1 a 2\n2 b 2\n2 b 3\n</T> </Generator>"),
            "t.gen:4:1: nondeterministic: state '#2' has two transitions on event 'b' (to '#2' "
            "and to '#3'); musel needs deterministic automata");
}

TEST(GenErrors, TheFirstNondeterministicChoiceInFileOrder) {
  EXPECT_EQ(error_of("<Generator> <T>\nq a p\np a q\np a p\nq a q\n</T> </Generator>"),
            "t.gen:4:1: nondeterministic: state 'p' has two transitions on event 'a' (to 'q' "
            "and to 'p'); musel needs deterministic automata");
}

TEST(GenErrors, SeveralInitialStates) {
  EXPECT_EQ(error_of("<Generator> g <Alphabet> a </Alphabet> <States> \"1\" \"5\" \"2\" "
                     "</States> <TransRel> 1 a 2 </TransRel>\n<InitStates> \"1\" \"1\" \"5\" "
                     "</InitStates> </Generator>"),
            "t.gen:2:22: 2 initial states ('1' and '5'); musel automata have at most one "
            "initial state");
  EXPECT_EQ(error_of("<Generator> <T> a e b  b e c  c e d  d f e  e f f </T>\n<I> a b c d e f "
                     "</I> </Generator>"),
            "t.gen:2:7: 6 initial states ('a', 'b', 'c', 'd' and 2 more); musel automata have "
            "at most one initial state");
}

TEST(GenErrors, BothCausesAreReported) {
  try {
    (void)gen("<Generator> <T>\n1 b 2\n1 b 3\n</T>\n<I> 1 2 </I> </Generator>");
    FAIL() << "expected parse_error";
  } catch (const parse_error& e) {
    ASSERT_EQ(e.diagnostics().size(), 2u);
    EXPECT_EQ(e.diagnostics()[0].str(),
              "t.gen:3:1: nondeterministic: state '#1' has two transitions on event 'b' (to "
              "'#2' and to '#3'); musel needs deterministic automata");
    EXPECT_EQ(e.diagnostics()[1].str(),
              "t.gen:5:7: 2 initial states ('#1' and '#2'); musel automata have at most one "
              "initial state");
  }
}

// ---------------------------------------------------------------------------------------
// Syntax errors: located, one clear message each

struct error_case {
  const char* name;
  const char* text;
  const char* message;
};

class GenSyntaxError : public testing::TestWithParam<error_case> {};

TEST_P(GenSyntaxError, Message) {
  EXPECT_EQ(error_of(GetParam().text), GetParam().message);
}

const error_case syntax_errors[] = {
    {"Empty", "", "t.gen:1:1: expected <Generator>, found end of file"},
    {"NotAGenerator", "<cGenerator> </cGenerator>",
     "t.gen:1:1: expected <Generator>, found <cGenerator>"},
    {"TextBeforeRoot", "hello <Generator>", "t.gen:1:1: expected <Generator>, found 'hello'"},
    {"UnterminatedString", "<Generator>\n\"abc\n", "t.gen:2:1: unterminated quoted string"},
    {"AngleInString", "<Generator> \"a<b\" ",
     "t.gen:1:15: '<' inside a quoted string (write &lt;)"},
    {"MissingTransRel", "<Generator> \"g\" <Alphabet> a </Alphabet> <Transrel> </Transrel>",
     "t.gen:1:42: expected <TransRel>, found <Transrel>"},
    {"MissingTransRelAtEnd", "<Generator> \"g\" </Generator>",
     "t.gen:1:17: expected <TransRel>, found </Generator>"},
    {"EndOfFileInSection", "<Generator> <Alphabet> a b\n",
     "t.gen:2:1: end of file inside <Alphabet> (opened at line 1)"},
    {"MismatchedEnd", "<Generator> <States> a </Alphabet>",
     "t.gen:1:24: </Alphabet> does not close <States> (opened at line 1)"},
    {"UnknownState",
     "<Generator> <Alphabet> a </Alphabet> <States> idle busy </States>\n<TransRel> idle a "
     "bussy </TransRel> </Generator>",
     "t.gen:2:19: unknown state 'bussy' (did you mean 'busy'?)"},
    {"UnknownStateIndex",
     "<Generator> <Alphabet> a </Alphabet> <States> p q </States> <TransRel> 1 a 3 </TransRel> "
     "</Generator>",
     "t.gen:1:76: unknown state index 3"},
    {"UnknownHugeStateIndexAsWritten",  // not 18446744073709551615
     "<Generator> <Alphabet> a </Alphabet> <States> p q </States> <TransRel> 1 a "
     "99999999999999999999 </TransRel> </Generator>",
     "t.gen:1:76: unknown state index 99999999999999999999"},
    {"UnknownHugeInitialIndexAsWritten",
     "<Generator> <Alphabet> a </Alphabet> <States> p q </States> <TransRel> </TransRel> "
     "<InitStates> 99999999999999999999 </InitStates> </Generator>",
     "t.gen:1:97: unknown state index 99999999999999999999"},
    {"UnknownEvent",
     "<Generator> <Alphabet> start stop </Alphabet> <States> p </States> <TransRel> p strat p "
     "</TransRel> </Generator>",
     "t.gen:1:81: event 'strat' is not in the alphabet (did you mean 'start'?)"},
    {"IncompleteTransition",
     "<Generator> <Alphabet> a </Alphabet> <States> p </States> <TransRel> p a </TransRel>",
     "t.gen:1:74: expected a target state, found </TransRel>"},
    {"StateAppearsTwice", "<Generator> <States> p q p </States>",
     "t.gen:1:26: state 'p' appears twice in <States>"},
    {"IndexAppearsTwice", "<Generator> <States> p 1 </States>",
     "t.gen:1:24: state index 1 appears twice in <States>"},
    {"IndexZero", "<Generator> <States> 0 </States>",
     "t.gen:1:22: state index 0 is invalid: libFAUDES indices start at 1"},
    {"IndexOutOfRange", "<Generator> <T> 4294967296 a 1 </T>",
     "t.gen:1:17: state index 4294967296 is out of range (libFAUDES indices are at most "
     "4294967295)"},
    {"MixedSuffixes", "<Generator> <States> a#1 b </States>",
     "t.gen:1:26: <States> mixes names with and without a #index suffix"},
    {"BadSuffix", "<Generator> <States> a#x </States>",
     "t.gen:1:22: invalid index suffix in 'a#x'"},
    {"SuffixOutsideStates",
     "<Generator> <States> a#1 </States> <TransRel/> <InitStates> a#1 </InitStates>",
     "t.gen:1:61: 'a#1': #index suffixes belong in <States> only"},
    {"InvalidStateName", "<Generator> <States> \"a b\" </States>",
     "t.gen:1:22: state name 'a b' is not valid: libFAUDES names are printable ASCII without "
     "blanks, '\"' or '#'"},
    {"InvalidEventName", "<Generator> <Alphabet> \"a\tb\" </Alphabet>",
     "t.gen:1:24: event name 'a b' is not valid: libFAUDES names are printable ASCII without "
     "blanks, '\"' or '#'"},
    {"OptionWithoutEvent", "<Generator> <Alphabet> +C+ a </Alphabet>",
     "t.gen:1:24: option '+C+' does not follow an event"},
    {"TooManyStates", "<Generator> <States> <Consecutive> 1 4000000000 </Consecutive>",
     "t.gen:1:22: too many states: at most 1048576 for a file of 62 bytes"},
    {"BadRange", "<Generator> <States> <Consecutive> 5 2 </Consecutive> </States>",
     "t.gen:1:22: invalid <Consecutive> range 5 to 2"},
    {"RangeNeedsIndices", "<Generator> <States> <Consecutive> a b </Consecutive> </States>",
     "t.gen:1:36: <Consecutive> needs two state indices"},
    {"InitStatesAfterMarkedStates",
     "<Generator> <States> p </States> <TransRel/> <MarkedStates> p </MarkedStates>\n"
     "<InitStates> p </InitStates> </Generator>",
     "t.gen:2:1: <InitStates> is out of place: the sections come in the order Alphabet, "
     "States, TransRel, InitStates, MarkedStates (libFAUDES would skip this one)"},
    {"InitStatesBeforeTransRel",
     "<Generator> <States> p </States> <InitStates> p </InitStates> <TransRel/> </Generator>",
     "t.gen:1:34: expected <TransRel>, found <InitStates>"},
    {"UnclosedGenerator", "<Generator> <TransRel/>\n",
     "t.gen:2:1: end of file inside <Generator> (opened at line 1)"},
    {"UnbalancedTail", "<Generator> <TransRel/> <Clocks> </Foo> </Generator>",
     "t.gen:1:34: </Foo> does not close <Clocks> (opened at line 1)"},
    {"MalformedTag", "<Generator> < States>", "t.gen:1:13: malformed tag"},
    {"UnexpectedAngle", "<Generator> > ", "t.gen:1:13: unexpected '>'"},
    {"XmlStateSetWithNameToken", "<Generator> \"g\" <StateSet> </StateSet>",
     "t.gen:1:17: <StateSet> belongs to the XML variant, which libFAUDES reads only when the "
     "generator's name is a name= attribute"},
    {"XmlStateNeedsId", "<Generator> <StateSet> <State name=\"a\"/> </StateSet>",
     "t.gen:1:24: <State> needs an id=\"k\" attribute (k >= 1)"},
    {"XmlTransitionUnknownEvent",
     "<Generator> <StateSet> <State id=\"1\"/> </StateSet> <TransitionRelation> <Transition "
     "x1=\"1\" event=\"e\" x2=\"1\"/> </TransitionRelation> </Generator>",
     "t.gen:1:73: event 'e' is not in the alphabet"},
    {"XmlTransitionRelationWithoutStateSet",
     "<Generator> <TransitionRelation> </TransitionRelation>",
     "t.gen:1:13: <TransitionRelation> (XML variant) needs a <StateSet> before it"},
    {"BinaryToken",
     "<Generator> =abc=", "t.gen:1:13: binary tokens (=...=) are not supported in .gen files"},
    {"BlankInReference", "<Generator> \"a&am p;\"",
     "t.gen:1:18: blank inside a character reference ('&...;')"},
};

INSTANTIATE_TEST_SUITE_P(Gen, GenSyntaxError, testing::ValuesIn(syntax_errors),
                         [](const testing::TestParamInfo<error_case>& i) { return i.param.name; });

// ---------------------------------------------------------------------------------------
// Writing and the round trip

TEST(GenWrite, GoldenOutput) {
  auto table = std::make_shared<event_table>();
  event_id go = table->add("go", true);
  event_id stop = table->add("stop");
  table->add("unused");  // in the table, not in this automaton's alphabet
  automaton_builder b(table, "machine");
  state_id idle = b.add_state("idle");
  state_id run = b.add_state("1");
  b.add_transition(idle, go, run);
  b.add_transition(run, stop, idle);
  b.set_initial(idle);
  b.set_marked(idle, true);
  automaton g = std::move(b).build();
  EXPECT_EQ(to_gen(g), R"(<Generator>
"machine"

<Alphabet>
"go" +C+ "stop"
</Alphabet>

<States>
"idle" "1"
</States>

<TransRel>
"idle" "go" "1"
"1" "stop" "idle"
</TransRel>

<InitStates>
"idle"
</InitStates>

<MarkedStates>
"idle"
</MarkedStates>

</Generator>
)");
}

TEST(GenWrite, UnnamedStatesAreWrittenByIndex) {
  auto table = std::make_shared<event_table>();
  event_id a = table->add("a");
  automaton_builder b(table);
  for (int i = 0; i < 4; ++i) b.add_state();
  for (state_id s = 0; s < 4; ++s) b.add_transition(s, a, (s + 1) % 4);
  b.set_marked(3, true);
  automaton g = std::move(b).build();  // no initial state
  const std::string text = to_gen(g);
  EXPECT_NE(text.find("<Consecutive> 1 4 </Consecutive>"), std::string::npos) << text;
  EXPECT_NE(text.find("4 \"a\" 1\n"), std::string::npos) << text;
  EXPECT_NE(text.find("<InitStates>\n</InitStates>"), std::string::npos) << text;
  expect_same(parse_gen(text, "back"), g);
}

TEST(GenWrite, RoundTripKeepsAnonymousIndices) {
  const std::string text = R"(<Generator> g <Alphabet> a b +C+ </Alphabet>
<States> 1 x#2 7 8 9 12 y#13 </States>
<TransRel> 1 a x  x b 7  7 a 12  12 b y  y a 1 </TransRel>
<InitStates> x </InitStates> <MarkedStates> 9 y </MarkedStates> </Generator>)";
  automaton g = gen(text);
  EXPECT_EQ(g.state_names(), (std::vector<std::string>{"#1", "x", "#7", "#8", "#9", "#12", "y"}));
  const std::string written = to_gen(g);
  EXPECT_NE(written.find("\"x#2\""), std::string::npos) << written;  // explicit indices
  expect_same(parse_gen(written, "back"), g);
}

TEST(GenWrite, NamesThatLookLikeNumbersStayNames) {
  auto table = std::make_shared<event_table>();
  event_id e = table->add("7");
  automaton_builder b(table, "n");
  state_id p = b.add_state("2");
  state_id q = b.add_state("true");
  state_id r = b.add_state("0x1");
  b.add_transition(p, e, r);
  b.add_transition(r, e, q);
  b.set_initial(r);
  automaton g = std::move(b).build();
  expect_same(parse_gen(to_gen(g), "back"), g);
}

TEST(GenWrite, EscapesMarkupCharacters) {
  auto table = std::make_shared<event_table>();
  event_id e = table->add("a<b");
  automaton_builder b(table, "x & \"y\"");
  state_id p = b.add_state("p&q>");
  b.add_transition(p, e, p);
  b.set_initial(p);
  automaton g = std::move(b).build();
  const std::string text = to_gen(g);
  EXPECT_NE(text.find("\"x &amp; &quot;y&quot;\""), std::string::npos) << text;
  EXPECT_NE(text.find("\"p&amp;q&gt;\" \"a&lt;b\" \"p&amp;q&gt;\""), std::string::npos) << text;
  expect_same(parse_gen(text, "back"), g);
}

TEST(GenWrite, StateNamesLibfaudesCannotHoldAreWrittenByIndex) {
  auto table = std::make_shared<event_table>();
  event_id e = table->add("e");
  automaton_builder b(table);
  state_id p = b.add_state("ok");
  state_id q = b.add_state("has blank");
  b.add_transition(p, e, q);
  automaton g = std::move(b).build();
  automaton back = parse_gen(to_gen(g), "back");
  EXPECT_EQ(back.state_names(), (std::vector<std::string>{"ok", "#2"}));
  EXPECT_EQ(back.next(0, 0), 1u);
}

TEST(GenWrite, EventNamesLibfaudesCannotHoldThrow) {
  auto table = std::make_shared<event_table>();
  event_id e = table->add("go#1");
  automaton_builder b(table);
  state_id p = b.add_state();
  b.add_transition(p, e, p);
  automaton g = std::move(b).build();
  try {
    (void)to_gen(g);
    FAIL() << "expected model_error";
  } catch (const model_error& err) {
    EXPECT_STREQ(err.what(),
                 "event 'go#1' cannot be written to a .gen file: libFAUDES names are printable "
                 "ASCII without blanks, '\"' or '#'");
  }
}

TEST(GenWrite, IndexNamesOneToNComeBack) {
  // Names "#1".."#n" are written as anonymous states 1..n, and parse_gen names anonymous
  // states by their index again.
  auto table = std::make_shared<event_table>();
  event_id a = table->add("a");
  automaton_builder b(table);
  b.add_state("#1");
  b.add_state("#2");
  b.add_transition(0, a, 1);
  const std::string text = to_gen(std::move(b).build());
  EXPECT_EQ(text.find('#'), std::string::npos) << text;
  automaton back = parse_gen(text, "back");
  EXPECT_EQ(back.state_names(), (std::vector<std::string>{"#1", "#2"}));
  EXPECT_EQ(back.next(0, a), 1u);
}

TEST(GenWrite, RandomRoundTrips) {
  // Random automata, named, unnamed and partly named, survive to_gen/parse_gen unchanged.
  std::mt19937 rng(20240611);
  for (int round = 0; round < 200; ++round) {
    auto table = std::make_shared<event_table>();
    const int events = 1 + static_cast<int>(rng() % 5);
    for (int e = 0; e < events; ++e) table->add("e" + std::to_string(e), rng() % 2 == 0);
    const int states = static_cast<int>(rng() % 12);
    const int naming = static_cast<int>(rng() % 3);  // none, all, "#k" gaps as parse_gen gives
    automaton_builder b(table, round % 2 ? "r" + std::to_string(round) : std::string());
    std::uint64_t k = 0;
    for (int s = 0; s < states; ++s) {
      k += 1 + rng() % 3;
      std::string name;
      if (naming == 1) name = "q" + std::to_string(s);
      if (naming == 2 && s > 0)
        name = rng() % 2 ? "#" + std::to_string(k) : "n" + std::to_string(s);
      if (naming == 2 && s == 0) name = "n0";  // all-"#k" names are the next test
      b.add_state(name);
      b.set_marked(static_cast<state_id>(s), rng() % 3 == 0);
    }
    for (int s = 0; s < states; ++s)
      for (event_id e = 0; e < static_cast<event_id>(events); ++e)
        if (rng() % 2) b.add_transition(s, e, static_cast<state_id>(rng() % states));
    for (event_id e = 0; e < static_cast<event_id>(events); ++e) b.add_to_alphabet(e);
    if (states > 0 && rng() % 4) b.set_initial(static_cast<state_id>(rng() % states));
    automaton g = std::move(b).build();
    SCOPED_TRACE(to_gen(g));
    expect_same(parse_gen(to_gen(g), "back"), g);
  }
}

// ---------------------------------------------------------------------------------------
// Hostile inputs (tests/data/gen): huge numbers and ranges, control bytes, unterminated
// markup. Written by hand while checking the fuzzer's reach; the fuzz runs themselves found
// nothing (fuzz/README.md). Each file's outcome is pinned here.

struct hostile_case {
  const char* file;
  const char* outcome;  // the exact error, or "states N transitions M"
};

class GenHostile : public testing::TestWithParam<hostile_case> {};

TEST_P(GenHostile, Outcome) {
  const std::string text = read_file(test_data_dir("gen") / GetParam().file);
  std::string outcome;
  try {
    automaton g = parse_gen(text, GetParam().file);
    outcome = "states " + std::to_string(g.num_states()) + " transitions " +
              std::to_string(g.num_transitions());
    expect_same(parse_gen(to_gen(g), "back"), g);
  } catch (const parse_error& e) {
    outcome = e.what();
  }
  EXPECT_EQ(outcome, GetParam().outcome);
}

const hostile_case hostile_cases[] = {
    {"huge_index.gen",
     "huge_index.gen:1:17: state index 99999999999999999999999 is out of range (libFAUDES "
     "indices are at most 4294967295)"},
    {"inf_index.gen",
     "inf_index.gen:1:17: state index inf is out of range (libFAUDES indices are at most "
     "4294967295)"},
    {"index_boundary.gen", "states 6 transitions 1"},
    {"control_bytes.gen", "states 2 transitions 1"},
    {"consecutive_huge.gen",
     "consecutive_huge.gen:1:22: too many states: at most 1048576 for a file of 98 bytes"},
    {"marked_range_huge.gen", "marked_range_huge.gen:2:16: unknown state index 4"},
    {"unterminated_comment.gen",
     "unterminated_comment.gen:1:13: unterminated comment <!-- ... -->"},
};

INSTANTIATE_TEST_SUITE_P(Gen, GenHostile, testing::ValuesIn(hostile_cases),
                         [](const testing::TestParamInfo<hostile_case>& i) {
                           const std::string n = i.param.file;
                           return param_name(n.substr(0, n.find('.')));
                         });

TEST(GenHostile, IndexBoundaryNames) {
  automaton g = read_gen((test_data_dir("gen") / "index_boundary.gen").string());
  EXPECT_EQ(g.state_name(0), "#4294967290");
  EXPECT_EQ(g.state_name(5), "#4294967295");
  EXPECT_EQ(g.initial(), 5u);
}

TEST(GenHostile, DeepNestingInTheTailIsSkippedWithoutRecursion) {
  std::string text = "<Generator> <TransRel/>\n";
  for (int i = 0; i < 50000; ++i) text += "<X>";
  for (int i = 0; i < 50000; ++i) text += "</X>";
  text += "</Generator>";
  EXPECT_EQ(gen(text).num_states(), 0u);
  text.erase(text.size() - 20);  // cut inside the nesting
  EXPECT_EQ(error_of(text), "t.gen:2:349993: end of file inside <X> (opened at line 2)");
}
