use stepwise::gait::Walker;
use stepwise::linearize::{Linearizer, relative_disagreement};
use stepwise::models::compass_gait::Controls;
#[test]
fn scratch() {
    let w = Walker::default_walker().unwrap();
    let g = w.gait();
    println!("{:?}", g);
    let u = Controls::zeros();
    let mut jacs = vec![];
    for m in Linearizer::ALL {
        let (o, j) = w.linearize(m, &g.section, &u).unwrap();
        println!("{:?} {:?}", m, o.impact().unwrap().x_next);
        println!("{}", j.unwrap().a);
        println!("{}", j.unwrap().b);
        jacs.push(j.unwrap());
    }
    for j in &jacs { println!("{}", relative_disagreement(&jacs[0], j)); }
    let u = Controls::from([0.3, 0.2, 8.0, -4.0, 1.5, 0.5]);
    let x = g.section + stepwise::models::compass_gait::Section::new(0.01,-0.03,0.05,0.0);
    let mut jacs = vec![];
    for m in Linearizer::ALL {
        let (o, j) = w.linearize(m, &x, &u).unwrap();
        println!("{:?} {:?}", m, o);
        jacs.push(j.unwrap());
    }
    for j in &jacs { println!("{}", relative_disagreement(&jacs[0], j)); }
}
