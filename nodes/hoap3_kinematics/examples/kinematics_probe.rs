//! Prints poses, frame Jacobians and the centre of mass for configurations read from stdin, as JSON, so that an
//! independent implementation (the interop test runs Pinocchio) can compare them number for number.
//!
//! Input (stdin): `{"urdf_path": "config/hoap3.urdf" (optional; the embedded model otherwise),
//! "joint_names": [...], "configurations": [[...], ...]}`, each configuration in the order of `joint_names`.
//! Output (stdout): `{"robot", "joint_names", "frames", "total_mass_kg", "limits": {joint: [lower, upper, effort,
//! velocity]}, "results": [{"poses": [[x, y, z, r00, r01, ..., r22] per frame], "jacobians": [[6 x N row-major,
//! columns in the input's joint order] per frame], "com": [x, y, z], "com_jacobian": [3 x N row-major]}]}`.

use std::io::{BufWriter, Read, Write};

use anyhow::{bail, Context, Result};
use hoap3_kinematics::nalgebra::Matrix6xX;
use hoap3_kinematics::Robot;
use serde_json::Value;

fn main() -> Result<()> {
    let mut input = String::new();
    std::io::stdin()
        .read_to_string(&mut input)
        .context("reading stdin")?;
    let request: Value = serde_json::from_str(&input).context("stdin is not JSON")?;
    let robot = match request.get("urdf_path").and_then(Value::as_str) {
        Some(path) => Robot::from_urdf_file(path)?,
        None => Robot::hoap3()?,
    };
    let names: Vec<&str> = request["joint_names"]
        .as_array()
        .context("joint_names must be an array")?
        .iter()
        .map(|v| v.as_str().context("joint names are strings"))
        .collect::<Result<_>>()?;
    if names.len() != robot.dof() {
        bail!(
            "{} joint names given, the model has {} joints",
            names.len(),
            robot.dof()
        );
    }
    // column[i] = configuration index of the i-th input joint.
    let column: Vec<usize> = names
        .iter()
        .map(|n| robot.joint_index(n).map(|j| j.get()))
        .collect::<Result<_, _>>()?;
    let configurations = request["configurations"]
        .as_array()
        .context("configurations must be an array")?;

    let mut out = BufWriter::new(std::io::stdout().lock());
    write!(
        out,
        "{{\"robot\":{},\"joint_names\":{},",
        Value::from(robot.name()),
        Value::from(names.clone())
    )?;
    let frames: Vec<&str> = robot.frames().iter().map(|f| f.name()).collect();
    write!(
        out,
        "\"frames\":{},\"total_mass_kg\":{},\"limits\":{{",
        Value::from(frames),
        robot.total_mass_kg()
    )?;
    for (i, joint) in robot.joints().iter().enumerate() {
        let l = joint.limits();
        let sep = if i == 0 { "" } else { "," };
        write!(
            out,
            "{sep}{}:[{},{},{},{}]",
            Value::from(joint.name()),
            l.lower_rad,
            l.upper_rad,
            l.effort_nm,
            l.velocity_rad_s
        )?;
    }
    write!(out, "}},\"results\":[")?;

    let mut q = vec![0.0; robot.dof()];
    let mut poses = robot.new_frame_poses();
    let mut jacobian = Matrix6xX::zeros(robot.dof());
    for (c, configuration) in configurations.iter().enumerate() {
        let values = configuration
            .as_array()
            .with_context(|| format!("configuration {c} is not an array"))?;
        if values.len() != names.len() {
            bail!(
                "configuration {c} has {} values for {} joints",
                values.len(),
                names.len()
            );
        }
        for (value, &qi) in values.iter().zip(&column) {
            q[qi] = value
                .as_f64()
                .with_context(|| format!("configuration {c} holds a non-number"))?;
        }
        robot.forward_kinematics_into(&q, &mut poses)?;
        write!(out, "{}{{\"poses\":[", if c == 0 { "" } else { "," })?;
        for (f, pose) in poses.as_slice().iter().enumerate() {
            let t = pose.translation.vector;
            let r = pose.rotation.to_rotation_matrix();
            write!(
                out,
                "{}[{},{},{}",
                if f == 0 { "" } else { "," },
                t.x,
                t.y,
                t.z
            )?;
            for row in 0..3 {
                for col in 0..3 {
                    write!(out, ",{}", r[(row, col)])?;
                }
            }
            write!(out, "]")?;
        }
        write!(out, "],\"jacobians\":[")?;
        for f in 0..poses.len() {
            let frame = robot.frame_index(robot.frames()[f].name())?;
            // The path that recomputes kinematics, the one callers use most.
            robot.frame_jacobian_into(&q, frame, &mut jacobian)?;
            write!(out, "{}[", if f == 0 { "" } else { "," })?;
            for row in 0..6 {
                for (i, &qi) in column.iter().enumerate() {
                    write!(
                        out,
                        "{}{}",
                        if row == 0 && i == 0 { "" } else { "," },
                        jacobian[(row, qi)]
                    )?;
                }
            }
            write!(out, "]")?;
        }
        let com = robot.center_of_mass_from_poses(&poses)?;
        let com_jacobian = robot.center_of_mass_jacobian_from_poses(&poses)?;
        write!(
            out,
            "],\"com\":[{},{},{}],\"com_jacobian\":[",
            com.x, com.y, com.z
        )?;
        for row in 0..3 {
            for (i, &qi) in column.iter().enumerate() {
                write!(
                    out,
                    "{}{}",
                    if row == 0 && i == 0 { "" } else { "," },
                    com_jacobian[(row, qi)]
                )?;
            }
        }
        write!(out, "]}}")?;
    }
    writeln!(out, "]}}")?;
    out.flush()?;
    Ok(())
}
