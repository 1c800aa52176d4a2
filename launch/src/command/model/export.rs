//! `arm model export-urdf`: the robot as URDF, to stdout or `--out FILE`.

use super::{load_spec, ExportArgs};
use crate::CliError;

/// The URDF text (written to `--out` when given, which then prints a one-line note instead).
pub(super) fn export(a: &ExportArgs) -> Result<String, CliError> {
    let robot = load_spec(&a.robot, a.tip.as_deref())?;
    let text = arm_model::urdf::to_urdf(&robot);
    match &a.out {
        None => Ok(text),
        Some(path) => {
            std::fs::write(path, &text)
                .map_err(|e| CliError::Io(format!("cannot write {}: {e}", path.display())))?;
            Ok(format!(
                "wrote {} ({} joints) to {}\n",
                robot.name,
                robot.n(),
                path.display()
            ))
        }
    }
}
