fn main() {
    let rig = sketchface_rig_builtin::builtin_rig().unwrap();
    let k = rig.shape_index("eyeBlink_L").unwrap();
    let s = &rig.shapes[k];
    let max = s.stats().max_displacement;
    let eye = &rig.landmarks["eye_l"].vertices;
    let p = &rig.neutral.positions;
    for &v in eye {
        let d = s.delta(v as usize);
        println!("{v} pos ({:.2},{:.2},{:.2}) |d|/max {:.2} d ({:.2},{:.2},{:.2})", p[v as usize].x, p[v as usize].y, p[v as usize].z, d.norm() / max, d.x, d.y, d.z);
    }
    println!("max {max}");
    let labels = sketchface_rig_init::surface::components(&rig);
    let m = sketchface_rig_init::surface::motion(&rig);
    let part = sketchface_rig_init::surface::skin_part(&labels, &m);
    let inp: Vec<bool> = labels.iter().map(|&l| l == part).collect();
    let cam = sketchface_rig_builtin::builtin_camera();
    let vis = sketchface_rig_init::surface::visible(&rig, &inp, &cam);
    let loops = sketchface_rig_init::surface::boundary_loops(&rig, &vis);
    let bagset = &rig.groups["mouth_bag"];
    for l in &loops { println!("loop {} first {:?} bag {}", l.len(), &l[..l.len().min(80)], l.iter().filter(|v| bagset.contains(v)).count()); }
    let init = sketchface_rig_init::init_rig(&rig).unwrap();
    for (c, w) in init.chains.iter().zip(&init.walked) { println!("{} picks {:?}\n walked {:?}", c.region, c.picks, w); }
    let mouth = &rig.landmarks["mouth"].vertices;
    println!("mouth {:?}", mouth);
    let bag = &rig.groups["mouth_bag"];
    println!("bag {} hidden-in-bag {}", bag.len(), bag.iter().filter(|&&v| !vis[v as usize]).count());
    println!("hidden not bag {}", (0..rig.vertex_count()).filter(|&v| !vis[v] && !bag.contains(&(v as u32))).count());
}
