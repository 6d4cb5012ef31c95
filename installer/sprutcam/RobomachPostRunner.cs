// robomach for SprutCAM X: the post-side hook (template).
//
// SprutCAM X posts are C# classes (Postprocessor : TPostprocessor). After a post has written
// its NC files, SprutCAM calls OnFinalizeNCFiles(TNCFilesManager ncFiles); this helper starts
// `robomach cam` on those files, so that the optimized program, the workbook and the report
// appear beside them in <stem>-robomach/ (see installer/sprutcam/README.md).
//
// Install: copy this file into the folder of your robot post (beside its Postprocessor.cs), then
// add to the post's Postprocessor class (or into its existing OnFinalizeNCFiles):
//
//     public override void OnFinalizeNCFiles(TNCFilesManager ncFiles)
//     {
//         var files = new List<string>();
//         for (int i = 0; i < ncFiles.FileCount; i++)
//             files.Add(ncFiles[i].OutputFileName);
//         RobomachPostRunner.Run(files, RobomachPostRunner.DefaultExecutable(), null, false);
//     }
//
// `robomach cam` exits with 0 and prints a short summary, or exits with 1 and prints one line
// saying what went wrong. Run() writes the summary to robomach-cam.log beside the first file and
// throws with the one-line message on failure, which SprutCAM shows in its message window.

using System;
using System.Collections.Generic;
using System.Diagnostics;
using System.IO;
using System.Text;

namespace SprutTechnology.SCPostprocessor
{
    public static class RobomachPostRunner
    {
        /// <summary>The robomach executable: %ROBOMACH_EXE% if set, else robomach(.exe) in the
        /// install prefix written by installer/install.ps1 (%LOCALAPPDATA%\robomach\bin), else
        /// "robomach" on the PATH.</summary>
        public static string DefaultExecutable()
        {
            string env = Environment.GetEnvironmentVariable("ROBOMACH_EXE");
            if (!string.IsNullOrEmpty(env))
                return env;
            string local = Environment.GetFolderPath(Environment.SpecialFolder.LocalApplicationData);
            string installed = Path.Combine(local, "robomach", "bin", "robomach.exe");
            return File.Exists(installed) ? installed : "robomach";
        }

        static string Quote(string s)
        {
            return "\"" + s.Replace("\"", "\\\"") + "\"";
        }

        /// <summary>Runs `robomach cam` on the written files. settings: a robomach.toml (null:
        /// the one beside the program or one folder up, else the documented defaults);
        /// inPlace: replace the programs by the optimized ones (keeping .bak copies).</summary>
        public static string Run(IList<string> files, string executable, string settings, bool inPlace)
        {
            if (files == null || files.Count == 0)
                return "";
            var args = new StringBuilder("cam --quiet");
            foreach (string f in files)
                args.Append(' ').Append(Quote(f));
            if (!string.IsNullOrEmpty(settings))
                args.Append(" --settings ").Append(Quote(settings));
            if (inPlace)
                args.Append(" --in-place");
            var info = new ProcessStartInfo(executable, args.ToString())
            {
                UseShellExecute = false,
                RedirectStandardOutput = true,
                RedirectStandardError = true,
                CreateNoWindow = true,
                WorkingDirectory = Path.GetDirectoryName(files[0]) ?? "."
            };
            string stdout, stderr;
            int code;
            using (var p = Process.Start(info))
            {
                if (p == null)
                    throw new Exception("robomach: could not start " + executable);
                var err = p.StandardError.ReadToEndAsync();
                stdout = p.StandardOutput.ReadToEnd();
                p.WaitForExit();
                stderr = err.Result;
                code = p.ExitCode;
            }
            string log = Path.Combine(Path.GetDirectoryName(files[0]) ?? ".", "robomach-cam.log");
            File.WriteAllText(log, stdout + stderr);
            if (code != 0)
                throw new Exception(stderr.Trim().Length > 0 ? stderr.Trim() : "robomach cam failed (exit " + code + ")");
            return stdout;
        }
    }
}
