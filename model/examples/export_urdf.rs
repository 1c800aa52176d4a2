//! Writes a built-in robot as URDF to stdout (what `arm model export-urdf` does).
//!
//! ```sh
//! cargo run -p arm-model --example export_urdf -- paper6 > paper6.urdf
//! ```

fn main() {
    let name = std::env::args().nth(1).unwrap_or_else(|| "paper6".into());
    match arm_model::Robot::builtin(&name) {
        Ok(robot) => print!("{}", arm_model::urdf::to_urdf(&robot)),
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    }
}
