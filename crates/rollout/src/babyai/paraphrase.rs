//! Mission paraphrases: the thesis' synonym substitutions (Table 4.8, reference spec §3.1), each
//! word replaced by a uniform choice among itself and its synonyms.

use nprandom::NpRandom;

/// Verb phrases (the first two words) and their synonyms, the phrase itself first.
const VERBS: &[(&str, &[&str])] = &[
    (
        "go to",
        &["go to", "move to", "navigate to", "proceed to", "advance to", "make your way to", "head to"],
    ),
    ("pick up", &["pick up", "grab", "take", "get", "remove", "collect"]),
];

/// Colours and their synonyms.
const COLORS: &[(&str, &[&str])] = &[
    ("blue", &["blue", "azure", "sapphire", "cyan"]),
    ("green", &["green", "emerald"]),
    ("red", &["red", "scarlet", "crimson", "ruby", "carmine", "vermilion"]),
    ("purple", &["purple", "violet", "lavender", "lilac"]),
    ("yellow", &["yellow", "gold", "amber", "lemon", "mustard", "ochre"]),
    ("grey", &["grey", "gray", "silver"]),
];

/// Object nouns and their synonyms.
const OBJECTS: &[(&str, &[&str])] = &[
    ("ball", &["ball", "sphere", "orb", "globe", "circle", "marble"]),
    ("box", &["box", "cube", "cuboid", "chest", "crate", "square", "rectangle"]),
    ("key", &["key"]),
    ("object", &["object", "thing", "item"]),
];

fn synonyms(table: &'static [(&str, &[&str])], word: &str) -> Option<&'static [&'static str]> {
    table.iter().find(|(w, _)| *w == word).map(|(_, s)| *s)
}

fn choose(rng: &mut NpRandom, options: &[&'static str]) -> &'static str {
    options[rng.integers(0, options.len() as i64) as usize]
}

/// Paraphrase `mission`: `<verb> <article> [colour] <object> <rest>` gets its verb, colour and
/// object replaced by random synonyms; the article and the rest stay. Missions that do not have
/// that shape (e.g. `put ... next to ...`, `open the door`) are returned unchanged.
pub fn paraphrase(mission: &str, rng: &mut NpRandom) -> String {
    let words: Vec<&str> = mission.split(' ').collect();
    if words.len() < 4 || !matches!(words[2], "the" | "a") {
        return mission.to_string();
    }
    let Some(verbs) = synonyms(VERBS, &format!("{} {}", words[0], words[1])) else {
        return mission.to_string();
    };
    let mut out = vec![choose(rng, verbs), words[2]];
    let mut at = 3;
    if let Some(colors) = synonyms(COLORS, words[at]) {
        out.push(choose(rng, colors));
        at += 1;
    }
    match words.get(at).and_then(|w| synonyms(OBJECTS, w)) {
        Some(objects) => out.push(choose(rng, objects)),
        None => return mission.to_string(),
    }
    out.extend_from_slice(&words[at + 1..]);
    out.join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all(mission: &str) -> std::collections::BTreeSet<String> {
        let mut rng = NpRandom::from_seed_words(&[1]);
        (0..2000).map(|_| paraphrase(mission, &mut rng)).collect()
    }

    #[test]
    fn substitutes_verb_colour_and_object_including_the_identity() {
        let seen = all("go to the red ball");
        assert_eq!(seen.len(), 7 * 6 * 6);
        assert!(seen.contains("go to the red ball"));
        assert!(seen.contains("navigate to the scarlet sphere"));
        assert!(seen.contains("make your way to the vermilion marble"));
    }

    #[test]
    fn keeps_articles_and_the_rest_and_leaves_other_shapes_alone() {
        let seen = all("pick up a key in front of you");
        assert_eq!(seen.len(), 6);
        assert!(seen.iter().all(|m| m.ends_with(" a key in front of you")));
        assert!(seen.contains("grab a key in front of you"));
        assert_eq!(all("go to the object").len(), 7 * 3);
        for m in ["put the red ball next to the key", "open the door", "go to", "go to the door"] {
            assert_eq!(all(m).into_iter().collect::<Vec<_>>(), vec![m.to_string()]);
        }
    }
}
