use sketchface_core::progress::NoProgress;
use sketchface_core::MeshIo;
fn main() {
    let opts = sketchface_core::RigReadOptions { neutral: Some("generic_neutral_mesh.obj".into()), ..Default::default() };
    let rig = sketchface_io_obj::ObjIo.read_rig(std::path::Path::new("/work/shared/data/ict-facekit"), &opts, &NoProgress).unwrap();
    let labels = sketchface_rig_init::surface::components(&rig);
    let m = sketchface_rig_init::surface::motion(&rig);
    let part = sketchface_rig_init::surface::skin_part(&labels, &m);
    let inp: Vec<bool> = labels.iter().map(|&l| l == part).collect();
    println!("part {part} size {}", inp.iter().filter(|&&b| b).count());
    let loops = sketchface_rig_init::surface::boundary_loops(&rig, &inp);
    let eye = [1507u32, 1542, 1537, 1528, 1518, 1511];
    for l in &loops {
        let p = &rig.neutral.positions;
        let c = l.iter().map(|&v| p[v as usize]).sum::<sketchface_core::Vec3>() / l.len() as f64;
        println!("loop {} centre ({:.2},{:.2},{:.2}) has eye landmarks {}", l.len(), c.x, c.y, c.z, eye.iter().filter(|v| l.contains(v)).count());
    }
}
