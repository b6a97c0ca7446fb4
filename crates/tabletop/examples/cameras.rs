//! Write what CALVIN's two cameras see of the tabletop to PNGs, after a short scripted reach:
//! `cargo run --release -p tabletop --example cameras -- OUT_DIR`.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use tabletop::env::{Action, TabletopEnv};
use tabletop::render::RgbdImage;

fn write_png(path: &Path, img: &RgbdImage) -> Result<(), Box<dyn std::error::Error>> {
    let file = BufWriter::new(File::create(path)?);
    let mut enc = png::Encoder::new(file, img.width as u32, img.height as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header()?.write_image_data(&img.rgb)?;
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args().nth(1).unwrap_or_else(|| "docs/figures".into());
    let out = Path::new(&out);
    std::fs::create_dir_all(out)?;
    let mut env = TabletopEnv::new();
    env.reset(3)?;
    for _ in 0..6 {
        env.step(&Action::Relative([0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0]))?;
    }
    let (mut tris, mut stat, mut grip) = (Vec::new(), RgbdImage::new(200, 200), RgbdImage::new(84, 84));
    env.world().render_cameras(&mut tris, &mut stat, &mut grip);
    for (name, img) in [("tabletop-static.png", &stat), ("tabletop-gripper.png", &grip)] {
        write_png(&out.join(name), img)?;
        println!("wrote {}", out.join(name).display());
    }
    Ok(())
}
