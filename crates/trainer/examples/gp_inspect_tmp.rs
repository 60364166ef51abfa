use burn::module::Module;
use fairl_model::VrFunction;
fn main() {
    let run = std::path::PathBuf::from(std::env::args().nth(1).unwrap());
    let opened = fairl_trainer::run::open(&run).unwrap();
    let ds = fairl_trainer::data::load(&opened.config.data, &run, None).unwrap();
    let s = fairl_trainer::session::Session::new(&opened.config, ds, Some(opened.scaling)).unwrap();
    let model = s
        .vr_config
        .init(&s.device)
        .try_load_file(run.join("model.bpk"))
        .unwrap();
    if let VrFunction::Gp(g) = &model {
        println!(
            "beta {:.4} lambda {:?} active {}",
            g.beta(),
            g.lambda(),
            g.active_count()
        );
        let fu = g.f_u();
        println!(
            "f_u min {:.3} max {:.3}",
            fu.iter().cloned().fold(f64::INFINITY, f64::min),
            fu.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        );
    }
}
