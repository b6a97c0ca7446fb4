//! Our instruction set for the 34 tasks: at least ten training phrasings per task and one held-out
//! phrasing (never among the training ones), written for this project (not CALVIN's strings).
//! Block tasks are written once per family with a `{c}` slot for the colour.

use crate::oracle::{Place, Side, Task};

const ROTATE_LEFT: [&str; 11] = [
    "rotate the {c} block to the left",
    "turn the {c} block counterclockwise",
    "twist the {c} block a quarter turn to the left",
    "pick up the {c} block and turn it left",
    "spin the {c} block to the left",
    "give the {c} block a left turn",
    "turn the {c} cube leftwards",
    "rotate the {c} block anticlockwise",
    "grab the {c} block and rotate it to the left",
    "make the {c} block face left by turning it",
    "turn the {c} block left by ninety degrees",
];
const ROTATE_LEFT_HELD_OUT: &str = "take the {c} block and twist it counterclockwise";
const ROTATE_RIGHT: [&str; 11] = [
    "rotate the {c} block to the right",
    "turn the {c} block clockwise",
    "twist the {c} block a quarter turn to the right",
    "pick up the {c} block and turn it right",
    "spin the {c} block to the right",
    "give the {c} block a right turn",
    "turn the {c} cube rightwards",
    "rotate the {c} block in the clockwise direction",
    "grab the {c} block and rotate it to the right",
    "make the {c} block face right by turning it",
    "turn the {c} block right by ninety degrees",
];
const ROTATE_RIGHT_HELD_OUT: &str = "take the {c} block and twist it clockwise";
const PUSH_LEFT: [&str; 10] = [
    "push the {c} block to the left",
    "slide the {c} block leftwards",
    "shove the {c} block to the left side",
    "nudge the {c} block over to the left",
    "move the {c} block left by pushing it",
    "push the {c} block toward the left",
    "sweep the {c} block to the left",
    "press against the {c} block and move it left",
    "slide the {c} cube to the left along the table",
    "give the {c} block a push to the left",
];
const PUSH_LEFT_HELD_OUT: &str = "without lifting it, move the {c} block left";
const PUSH_RIGHT: [&str; 10] = [
    "push the {c} block to the right",
    "slide the {c} block rightwards",
    "shove the {c} block to the right side",
    "nudge the {c} block over to the right",
    "move the {c} block right by pushing it",
    "push the {c} block toward the right",
    "sweep the {c} block to the right",
    "press against the {c} block and move it right",
    "slide the {c} cube to the right along the table",
    "give the {c} block a push to the right",
];
const PUSH_RIGHT_HELD_OUT: &str = "without lifting it, move the {c} block right";
const LIFT_TABLE: [&str; 10] = [
    "lift the {c} block off the table",
    "pick up the {c} block from the table",
    "raise the {c} block from the desk",
    "grab the {c} block on the table and lift it",
    "take the {c} block off the table surface",
    "pick the {c} block up from the desk",
    "lift up the {c} block lying on the table",
    "grasp the {c} block from the tabletop",
    "hold the {c} block up above the table",
    "get the {c} block off the table",
];
const LIFT_TABLE_HELD_OUT: &str = "the {c} block on the table: pick it up";
const LIFT_SLIDER: [&str; 10] = [
    "lift the {c} block out of the cabinet",
    "pick up the {c} block from the shelf behind the sliding door",
    "take the {c} block out of the cupboard",
    "grab the {c} block inside the cabinet",
    "raise the {c} block from the slider compartment",
    "get the {c} block from the cabinet",
    "pick the {c} block up from inside the cabinet",
    "lift the {c} block sitting in the cupboard",
    "grasp the {c} block in the sliding cabinet",
    "take out the {c} block from behind the door",
];
const LIFT_SLIDER_HELD_OUT: &str = "reach into the cabinet and lift the {c} block";
const LIFT_DRAWER: [&str; 10] = [
    "lift the {c} block out of the drawer",
    "pick up the {c} block from the drawer",
    "take the {c} block out of the drawer",
    "grab the {c} block inside the drawer",
    "raise the {c} block from the open drawer",
    "get the {c} block from the drawer",
    "pick the {c} block up out of the drawer",
    "lift the {c} block lying in the drawer",
    "grasp the {c} block in the drawer",
    "remove the {c} block from the drawer",
];
const LIFT_DRAWER_HELD_OUT: &str = "reach into the drawer and lift the {c} block";

const SLIDER_LEFT: ([&str; 10], &str) = (
    [
        "move the sliding door to the left",
        "slide the door left",
        "push the sliding panel to the left",
        "open the cabinet by sliding its door left",
        "shift the slider to the left side",
        "move the slider leftwards",
        "drag the sliding door to the left",
        "slide the cabinet door over to the left",
        "pull the sliding door left",
        "move the door of the cabinet to the left",
    ],
    "grab the handle of the sliding door and move it left",
);
const SLIDER_RIGHT: ([&str; 10], &str) = (
    [
        "move the sliding door to the right",
        "slide the door right",
        "push the sliding panel to the right",
        "slide the cabinet door right",
        "shift the slider to the right side",
        "move the slider rightwards",
        "drag the sliding door to the right",
        "slide the cabinet door over to the right",
        "pull the sliding door right",
        "move the door of the cabinet to the right",
    ],
    "grab the handle of the sliding door and move it right",
);
const OPEN_DRAWER: ([&str; 10], &str) = (
    [
        "open the drawer",
        "pull the drawer open",
        "pull out the drawer",
        "slide the drawer open",
        "open up the drawer",
        "grab the drawer handle and pull",
        "draw the drawer out",
        "pull the drawer toward you",
        "get the drawer open",
        "open the drawer under the table",
    ],
    "take the drawer's handle and pull it out",
);
const CLOSE_DRAWER: ([&str; 10], &str) = (
    [
        "close the drawer",
        "push the drawer shut",
        "push in the drawer",
        "slide the drawer closed",
        "shut the drawer",
        "grab the drawer handle and push",
        "push the drawer back in",
        "push the drawer away from you",
        "get the drawer closed",
        "close the drawer under the table",
    ],
    "take the drawer's handle and push it in",
);
const PLACE_SLIDER: ([&str; 10], &str) = (
    [
        "put the block you hold into the cabinet",
        "place the grasped block in the cupboard",
        "set the block down inside the cabinet",
        "put the block in the slider compartment",
        "store the held block in the cabinet",
        "drop the block you are holding into the cabinet",
        "place the object in the sliding cabinet",
        "put it away in the cabinet",
        "lay the block down behind the sliding door",
        "move the held block into the cupboard and let go",
    ],
    "the block in your hand goes into the cabinet",
);
const PLACE_DRAWER: ([&str; 10], &str) = (
    [
        "put the block you hold into the drawer",
        "place the grasped block in the drawer",
        "set the block down inside the drawer",
        "drop the block into the open drawer",
        "store the held block in the drawer",
        "put the block you are holding in the drawer",
        "place the object in the drawer",
        "put it away in the drawer",
        "lay the block down in the drawer",
        "move the held block into the drawer and let go",
    ],
    "the block in your hand goes into the drawer",
);
const STACK: ([&str; 10], &str) = (
    [
        "stack the blocks",
        "put the block on top of another block",
        "place one block onto another",
        "stack the block you hold on another block",
        "build a tower of two blocks",
        "set the block down on top of the other block",
        "pile one block on another",
        "put the grasped block on a block",
        "stack one cube on another",
        "place the block so it rests on another block",
    ],
    "make a stack by putting your block onto another",
);
const UNSTACK: ([&str; 10], &str) = (
    [
        "unstack the blocks",
        "take the top block off the stack",
        "remove the block from the top of the other",
        "lift the upper block off the stack",
        "take the stacked block down",
        "separate the stacked blocks",
        "pick the top block off the tower",
        "take apart the stack",
        "remove the upper block from the stack",
        "get the top block off the other block",
    ],
    "break up the stack of blocks",
);
const BULB_ON: ([&str; 10], &str) = (
    [
        "turn on the light bulb",
        "switch the lamp on",
        "push the switch up",
        "turn the bulb on",
        "slide the switch up to light the bulb",
        "make the light bulb glow",
        "switch on the yellow light",
        "move the switch upwards",
        "turn on the lamp",
        "light up the bulb",
    ],
    "use the switch so the bulb lights up",
);
const BULB_OFF: ([&str; 10], &str) = (
    [
        "turn off the light bulb",
        "switch the lamp off",
        "push the switch down",
        "turn the bulb off",
        "slide the switch down to turn off the bulb",
        "make the light bulb go dark",
        "switch off the yellow light",
        "move the switch downwards",
        "turn off the lamp",
        "put the bulb out",
    ],
    "use the switch so the bulb goes dark",
);
const LED_ON: ([&str; 10], &str) = (
    [
        "turn on the led",
        "press the button to switch the green light on",
        "push the button",
        "switch on the led",
        "make the green light come on",
        "press the button to turn the led on",
        "light up the green led",
        "push the button down to turn on the light",
        "turn the green light on",
        "activate the led with the button",
    ],
    "hit the button so the green light turns on",
);
const LED_OFF: ([&str; 10], &str) = (
    [
        "turn off the led",
        "press the button to switch the green light off",
        "push the button again",
        "switch off the led",
        "make the green light go out",
        "press the button to turn the led off",
        "turn the green led off",
        "push the button down to turn off the light",
        "turn the green light off",
        "deactivate the led with the button",
    ],
    "hit the button so the green light turns off",
);
const PUSH_INTO_DRAWER: ([&str; 10], &str) = (
    [
        "push the block into the drawer",
        "sweep the block off the table into the drawer",
        "shove the block into the open drawer",
        "slide the block over the edge into the drawer",
        "push a block from the table into the drawer",
        "nudge the block into the drawer",
        "move the block into the drawer by pushing it",
        "push the block off the desk into the drawer",
        "sweep a block into the drawer",
        "drive the block into the drawer without lifting it",
    ],
    "without grasping it, get the block into the drawer",
);

fn block_family(task: Task) -> Option<(&'static [&'static str], &'static str, &'static str)> {
    let colour = |b: crate::scene::Block| b.name();
    Some(match task {
        Task::Rotate(b, Side::Left) => (&ROTATE_LEFT, ROTATE_LEFT_HELD_OUT, colour(b)),
        Task::Rotate(b, Side::Right) => (&ROTATE_RIGHT, ROTATE_RIGHT_HELD_OUT, colour(b)),
        Task::Push(b, Side::Left) => (&PUSH_LEFT, PUSH_LEFT_HELD_OUT, colour(b)),
        Task::Push(b, Side::Right) => (&PUSH_RIGHT, PUSH_RIGHT_HELD_OUT, colour(b)),
        Task::Lift(b, Place::Table) => (&LIFT_TABLE, LIFT_TABLE_HELD_OUT, colour(b)),
        Task::Lift(b, Place::Slider) => (&LIFT_SLIDER, LIFT_SLIDER_HELD_OUT, colour(b)),
        Task::Lift(b, Place::Drawer) => (&LIFT_DRAWER, LIFT_DRAWER_HELD_OUT, colour(b)),
        _ => return None,
    })
}

fn fixed_family(task: Task) -> &'static ([&'static str; 10], &'static str) {
    match task {
        Task::MoveSlider(Side::Left) => &SLIDER_LEFT,
        Task::MoveSlider(Side::Right) => &SLIDER_RIGHT,
        Task::OpenDrawer => &OPEN_DRAWER,
        Task::CloseDrawer => &CLOSE_DRAWER,
        Task::PlaceInSlider => &PLACE_SLIDER,
        Task::PlaceInDrawer => &PLACE_DRAWER,
        Task::StackBlock => &STACK,
        Task::UnstackBlock => &UNSTACK,
        Task::TurnOnLightbulb => &BULB_ON,
        Task::TurnOffLightbulb => &BULB_OFF,
        Task::TurnOnLed => &LED_ON,
        Task::TurnOffLed => &LED_OFF,
        Task::PushIntoDrawer => &PUSH_INTO_DRAWER,
        Task::Rotate(..) | Task::Push(..) | Task::Lift(..) => unreachable!("block tasks have templates"),
    }
}

/// The training instructions for `task`.
pub fn instructions(task: Task) -> Vec<String> {
    match block_family(task) {
        Some((templates, _, c)) => templates.iter().map(|t| t.replace("{c}", c)).collect(),
        None => fixed_family(task).0.iter().map(|s| s.to_string()).collect(),
    }
}

/// The held-out instruction for `task` (evaluation only; never a training string).
pub fn held_out_instruction(task: Task) -> String {
    match block_family(task) {
        Some((_, template, c)) => template.replace("{c}", c),
        None => fixed_family(task).1.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn every_task_has_ten_distinct_training_strings_and_an_unseen_held_out_one() {
        let mut all_training = HashSet::new();
        let mut held_out = HashSet::new();
        for task in Task::ALL {
            let train = instructions(task);
            let distinct: HashSet<_> = train.iter().collect();
            assert!(train.len() >= 10 && distinct.len() == train.len(), "{}", task.name());
            all_training.extend(train);
            assert!(held_out.insert(held_out_instruction(task)), "{}: held-out string reused", task.name());
        }
        // No training string names two tasks, and no held-out string is ever a training string.
        let total: usize = Task::ALL.iter().map(|&t| instructions(t).len()).sum();
        assert_eq!(all_training.len(), total);
        assert!(held_out.iter().all(|h| !all_training.contains(h)));
        assert!(instructions(Task::Lift(crate::scene::Block::Pink, Place::Drawer))[0].contains("pink"));
    }
}
