//! `robomach stiffness`: the 6x6 Cartesian stiffness and the Eq. 15 stiffnesses at one pose.

use crate::cli::{Finished, load_job, parse_list};
use crate::pipeline::stiffness::pose_stiffness;
use nalgebra::Vector3;
use robomach::joint_compliance::MAX_JACOBIAN_CONDITION;
use robomach::robot::{Frame, Joints, Robot};
use std::path::Path;

/// The stiffness at `q_deg` (controller joints, degrees) under `force_n` (robot base, N); robot
/// and tool from `job`, else the GP225 preset with a 300 mm tool. At a singular pose (condition
/// number of the Jacobian above [`MAX_JACOBIAN_CONDITION`]) it prints the pose and the singular
/// values only, no stiffness (it is unbounded along the lost direction), and fails.
pub fn run(job: Option<&Path>, q_deg: &str, force_n: &str) -> Result<Finished, String> {
    let (robot, tcp) = match job {
        Some(p) => {
            let j = load_job(p)?;
            (j.robot, j.cell.tcp)
        }
        None => (Robot::gp225(), robomach::cell::tcp_along_flange_z(0.3)),
    };
    let qd = parse_list::<6>("--q-deg", q_deg, "deg")?;
    let f = parse_list::<3>("--force-n", force_n, "N")?;
    let q = Joints::from_fn(|i, _| qd[i].to_radians());
    let tcp = Frame::from(&tcp);
    let force = Vector3::new(f[0], f[1], f[2]);
    let ps = pose_stiffness(&robot, &tcp, &q, &force, q_deg)?;
    let (s, pose) = (&ps.stiffness, &ps.pose);
    let mut t = String::new();
    t.push_str(&format!("{} at q = [{}] deg, TCP {:.1} mm from the flange\n", robot.name, q_deg, tcp.p.norm() * 1e3));
    t.push_str(&format!(
        "tool tip [mm]: ({:.1}, {:.1}, {:.1}), tool axis (flange z): ({:.4}, {:.4}, {:.4})\n",
        pose.p.x * 1e3,
        pose.p.y * 1e3,
        pose.p.z * 1e3,
        pose.r[(0, 2)],
        pose.r[(1, 2)],
        pose.r[(2, 2)]
    ));
    let sv = s.jacobian_singular_values;
    t.push_str(&format!(
        "Jacobian singular values (m/rad, rad/rad): {}; condition number {:.3e}\n",
        sv.iter().map(|v| format!("{v:.3e}")).collect::<Vec<_>>().join(", "),
        s.jacobian_condition()
    ));
    if s.singular() {
        t.push_str(&format!(
            "warning: singular pose (condition number above {MAX_JACOBIAN_CONDITION:.0e}): the Cartesian stiffness is unbounded along the lost direction and the deflection is not reliable; no stiffness is given. Move away from the singularity (e.g. joint 5 away from 0 deg for the wrist).\n"
        ));
        return Ok(Finished {
            text: t,
            failure: Some(format!(
                "--q-deg {q_deg}: singular pose of {} (smallest Jacobian singular value {:.1e}, condition number {:.1e})",
                robot.name,
                sv[5],
                s.jacobian_condition()
            )),
        });
    }
    t.push_str(&format!("force [N]: ({}, {}, {})\n", f[0], f[1], f[2]));
    let d = s.deflection * 1e3;
    t.push_str(&format!("deflection FK(q + dtheta) - FK(q) [mm]: ({:.4}, {:.4}, {:.4})\n", d.x, d.y, d.z));
    let k = s.axis_stiffness / 1e3;
    t.push_str(&format!("Eq. 15 stiffness |F_i / d_i| [N/mm]: K_x = {:.1}, K_y = {:.1}, K_z = {:.1}\n", k.x, k.y, k.z));
    let c = s.inverse_diagonal_compliance / 1e3;
    t.push_str(&format!("1/C_xx, 1/C_yy, 1/C_zz [N/mm]: {:.1}, {:.1}, {:.1}\n", c.x, c.y, c.z));
    let e = s.principal_stiffness / 1e3;
    t.push_str(&format!("principal translational stiffness [N/mm]: {:.1} / {:.1} / {:.1}\n", e.x, e.y, e.z));
    // Not singular (checked above): the 6x6 stiffness exists.
    if let Some(m) = s.stiffness {
        t.push_str("Cartesian stiffness (6x6, base frame; rows/cols x y z rx ry rz; units N/m, N/rad, N m/m, N m/rad):\n");
        for i in 0..6 {
            t.push_str("  ");
            for j in 0..6 {
                t.push_str(&format!("{:>13.5e}", m[(i, j)]));
            }
            t.push('\n');
        }
    }
    t.push_str("(joint stiffness: published Digital-Model values, x10^3 scale; an estimate, see docs/data.md)\n");
    Ok(t.into())
}
