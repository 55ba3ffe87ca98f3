use stepwise::cost::FootholdCost;
use stepwise::linearize::Linearizer;
use stepwise::models::compass_gait::Controls;
use stepwise::mpc::Ground;
use stepwise::scenario::Scenario;
fn main() {
    let sc = Scenario::paper().unwrap();
    let v = sc.ground.view(0, 0.0);
    for p in [2.10, 2.13, 2.1418, 2.16, 2.2, 2.25] {
        println!("{p} {} {:?}", v.cost(p), v.local(p));
    }
    let w = &sc.setup.walker;
    let (_, j) = w.linearize(Linearizer::Analytic, &w.gait().section, &Controls::zeros()).unwrap();
    println!("{}", j.unwrap().b);
}
