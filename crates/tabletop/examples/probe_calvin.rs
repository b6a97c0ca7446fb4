// Scratch probe (not committed): run first tasks of CALVIN chains whose name starts with a prefix
// and print the target block's motion.
use tabletop::eval_starts::{parse_chains, parse_starts, EP_LEN};
use tabletop::expert::Expert;
use tabletop::{Action, TabletopEnv, Task};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let prefix = args.first().cloned().unwrap_or_default();
    if prefix == "play" {
        use tabletop::play::{generate_play, PlayConfig};
        for p in [1.0, 0.0] {
            let mut per = std::collections::BTreeMap::new();
            let (mut n, mut ok) = (0, 0);
            for seed in 0..24u64 {
                let e = generate_play(seed, &PlayConfig { eval_start: p, ..PlayConfig::default() }).unwrap();
                for sg in &e.segments {
                    n += 1;
                    ok += sg.solved as usize;
                    let x = per.entry(sg.task.name()).or_insert((0, 0));
                    x.0 += 1;
                    x.1 += sg.solved as usize;
                }
            }
            println!("eval_start {p}: {ok}/{n} attempts solved");
            for (t, (a, b)) in per {
                if b * 10 < a * 8 {
                    println!("  {t}: {b}/{a}");
                }
            }
        }
        return;
    }
    let only_fail = args.iter().any(|a| a == "-f");
    let trace: Option<usize> =
        args.iter().position(|a| a == "-t").and_then(|k| args.get(k + 1)).and_then(|s| s.parse().ok());
    let starts = parse_starts(include_str!("../tests/data/calvin_eval_starts.csv")).unwrap();
    let chains = parse_chains(include_str!("../tests/data/calvin_eval_chains.csv")).unwrap();
    let mut env = TabletopEnv::new();
    let (mut n, mut ok) = (0, 0);
    let sampled = args.iter().any(|a| a == "-s");
    let items: Vec<(usize, Task)> = if sampled {
        Task::ALL
            .iter()
            .filter(|t| t.name().starts_with(&prefix))
            .flat_map(|&t| (0..100).map(move |s| (s, t)))
            .collect()
    } else {
        chains.iter().map(|c| (c.start, c.tasks[0])).collect()
    };
    for (i, &(start_ix, task)) in items.iter().enumerate() {
        if !task.name().starts_with(&prefix) {
            continue;
        }
        if trace.is_some_and(|t| t != i) {
            continue;
        }
        n += 1;
        let obs0 = if sampled {
            tabletop::expert::prepare_start(&mut env, task, start_ix as u64).unwrap()
        } else {
            let s = &starts[start_ix];
            env.reset_to_state(&s.robot_obs, &s.scene_obs).unwrap()
        };
        let start = env.scene_info();
        let mut e = match Expert::new(task, &obs0, &start) {
            Ok(e) => e,
            Err(e) => {
                println!("{i} {}: {e}", task.name());
                continue;
            }
        };
        let mut obs = obs0;
        let mut solved = None;
        let mut maxtcp = 0.0f64;
        for k in 1..=(if sampled { 240 } else { EP_LEN }) {
            let a = e.act(&obs).unwrap_or(Action::Relative([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]));
            obs = env.step(&a).unwrap();
            if trace.is_some() {
                let r = &obs.robot_obs;
                let b = match task {
                    Task::Push(b, _) | Task::Rotate(b, _) | Task::Lift(b, _) => b,
                    _ => tabletop::scene::Block::Red,
                };
                let o = &obs.scene_obs[6 + 6 * b.index()..12 + 6 * b.index()];
                let Action::Relative(av) = a else { panic!() };
                println!("{k:3} q {:.2?} tcp ({:.3},{:.3},{:.3}) rpy ({:.2},{:.2},{:.2}) w {:.4} g {:+.0} blk ({:.3},{:.3},{:.3}) ({:.2},{:.2},{:.2}) c {:?} rc {:?}", &r[7..14], r[0], r[1], r[2], r[3], r[4], r[5], r[6], av[6], o[0], o[1], o[2], o[3], o[4], o[5], env.scene_info().block(b).contacts, env.scene_info().robot_contacts);
            }
            if task.check(&start, &env.scene_info()) {
                solved = Some(k);
                break;
            }
            let _ = &mut maxtcp;
        }
        if solved.is_some() {
            ok += 1;
        }
        if only_fail && solved.is_some() {
            continue;
        }
        let end = env.scene_info();
        let b = match task {
            Task::Push(b, _) | Task::Rotate(b, _) | Task::Lift(b, _) => Some(b),
            _ => None,
        };
        if let Some(b) = b {
            let (p0, p1) = (start.block(b).pos, end.block(b).pos);
            let y0 = tabletop::euler::euler_from_quaternion(&start.block(b).orn);
            let y1 = tabletop::euler::euler_from_quaternion(&end.block(b).orn);
            println!("{i} {} {:?}: p0 ({:.3},{:.3},{:.3}) yaw0 {:.2} -> d ({:+.3},{:+.3},{:+.3}) e ({:+.2},{:+.2},{:+.2}) c0 {:?} c1 {:?} tcp ({:.3},{:.3},{:.3})",
                task.name(), solved, p0.x, p0.y, p0.z, y0.z, p1.x-p0.x, p1.y-p0.y, p1.z-p0.z, y1.x, y1.y, y1.z-y0.z,
                start.block(b).contacts, end.block(b).contacts, obs.robot_obs[0], obs.robot_obs[1], obs.robot_obs[2]);
        } else {
            println!("{i} {} {:?}", task.name(), solved);
        }
    }
    println!("{ok}/{n}");
}
