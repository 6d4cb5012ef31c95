<#
.SYNOPSIS
robomach installer for Windows (PowerShell 5.1 or 7). Linux/macOS: installer/install.sh, the same options.

.DESCRIPTION
Builds the robomach CLI and the Python wheel (robomach, module robomach._native) from this source
tree and installs them:

  -Prefix DIR         the CLI into DIR\bin\robomach.exe, the wheel with `pip install --prefix DIR`
                      (DIR\Lib\site-packages: put it on PYTHONPATH).
  -Venv DIR           the wheel pip-installed into the virtual environment DIR (made with
                      `PYTHON -m venv` if it does not exist), the CLI into DIR\Scripts\robomach.exe.
  -RobodkPosts DIR    also copy the RoboDK adapter (Robomach_Optimizing.py) into RoboDK's Posts
                      folder DIR (e.g. C:\RoboDK\Posts).
  -Sprutcam DIR       also copy the SprutCAM X hook (installer\sprutcam\RobomachPostRunner.cs and
                      its README.md) into DIR, the folder of your SprutCAM post.
  -Profile NAME       cargo profile of both builds: release (default) or dev.
  -Python PY          the interpreter for the venv, pip and the wheel (default: py -3, else python).
  -Manifest FILE      where the manifest is written/read (default: DIR\share\robomach\install-manifest.txt).
  -Uninstall          remove exactly what the manifest lists: files whose content is still what was
                      installed, then the directories the install created if they are empty.
  -Help               this text.

The long option names of install.sh are accepted too (--prefix, --venv, --robodk-posts,
--sprutcam, --profile, --python, --manifest, --uninstall, --help).

Installing again with the same build and options changes nothing; a different build or options
first uninstalls the old manifest's files. An existing file of the same name as an adapter is never
overwritten.
#>
[CmdletBinding(PositionalBinding = $false)]
param(
    [string]$Prefix = "",
    [string]$Venv = "",
    [string]$RobodkPosts = "",
    [string]$Sprutcam = "",
    [Alias("Profile")][string]$BuildProfile = "release",
    [string]$Python = "",
    [string]$Manifest = "",
    [switch]$Uninstall,
    [switch]$Help,
    [Parameter(ValueFromRemainingArguments = $true)][string[]]$Rest = @()
)

$ErrorActionPreference = "Stop"
Set-StrictMode -Version 3.0

function Die([string]$Message) { [Console]::Error.WriteLine("install.ps1: error: $Message"); exit 1 }
function Note([string]$Message) { Write-Host "install.ps1: $Message" }

# install.sh-style long options
for ($i = 0; $i -lt $Rest.Count; $i++) {
    $opt = $Rest[$i]
    $needsValue = @("--prefix", "--venv", "--robodk-posts", "--sprutcam", "--profile", "--python", "--manifest")
    if ($needsValue -contains $opt) {
        if ($i + 1 -ge $Rest.Count) { Die "$opt needs a value" }
        $val = $Rest[$i + 1]; $i++
        switch ($opt) {
            "--prefix" { $Prefix = $val }
            "--venv" { $Venv = $val }
            "--robodk-posts" { $RobodkPosts = $val }
            "--sprutcam" { $Sprutcam = $val }
            "--profile" { $BuildProfile = $val }
            "--python" { $Python = $val }
            "--manifest" { $Manifest = $val }
        }
    } elseif ($opt -eq "--uninstall") { $Uninstall = $true }
    elseif ($opt -eq "--help" -or $opt -eq "-h") { $Help = $true }
    else { Die "unknown option '$opt' (see -Help)" }
}

if ($Help) { Get-Help -Detailed $PSCommandPath | Out-String | Write-Host; exit 0 }

function AbsPath([string]$p) {
    if ($p -eq "") { return "" }
    return [System.IO.Path]::GetFullPath([System.IO.Path]::Combine((Get-Location).ProviderPath, $p)).TrimEnd('\', '/')
}

$Root = Split-Path -Parent (Split-Path -Parent $PSCommandPath)
$Prefix = AbsPath $Prefix; $Venv = AbsPath $Venv; $RobodkPosts = AbsPath $RobodkPosts
$Sprutcam = AbsPath $Sprutcam; $Manifest = AbsPath $Manifest

if ($Prefix -ne "" -and $Venv -ne "") { Die "give -Prefix or -Venv, not both" }
if ($Prefix -eq "" -and $Venv -eq "") { Die "give -Prefix DIR or -Venv DIR (see -Help)" }
$Dest = if ($Prefix -ne "") { $Prefix } else { $Venv }
if ($Manifest -eq "") { $Manifest = Join-Path $Dest "share\robomach\install-manifest.txt" }
switch ($BuildProfile) {
    "release" { $ProfileDir = "release" }
    "dev" { $ProfileDir = "debug" }
    default { Die "-Profile must be release or dev, got '$BuildProfile'" }
}

function FileSha([string]$Path) { return (Get-FileHash -Algorithm SHA256 -LiteralPath $Path).Hash.ToLowerInvariant() }

# ---- uninstall --------------------------------------------------------------------------------

function Uninstall-Manifest([string]$m) {
    if (-not (Test-Path -LiteralPath $m -PathType Leaf)) { Die "no manifest at ${m}: nothing was installed there (or give -Manifest)" }
    $lines = Get-Content -LiteralPath $m -Encoding UTF8
    if ($lines.Count -eq 0 -or -not $lines[0].StartsWith("# robomach install manifest")) { Die "$m is not a robomach install manifest" }
    foreach ($line in $lines) {
        $parts = $line.Split(" ", 3)
        if ($parts.Count -lt 3 -or $parts[0] -ne "file") { continue }
        $hash = $parts[1]; $path = $parts[2]
        if (Test-Path -LiteralPath $path -PathType Leaf) {
            if ($hash -eq "-" -or (FileSha $path) -eq $hash) { Remove-Item -LiteralPath $path -Force }
            else { Note "kept $path (changed since it was installed)" }
        }
    }
    Remove-Item -LiteralPath $m -Force
    $dirs = @($lines | Where-Object { $_.StartsWith("dir - ") } | ForEach-Object { $_.Substring(6) } | Sort-Object -Property Length -Descending)
    foreach ($d in $dirs) {
        if (Test-Path -LiteralPath $d -PathType Container) {
            if (@(Get-ChildItem -LiteralPath $d -Force).Count -eq 0) { Remove-Item -LiteralPath $d -Force }
            else { Note "kept $d (not empty)" }
        }
    }
    Note "uninstalled what $m listed"
}

if ($Uninstall) { Uninstall-Manifest $Manifest; exit 0 }

# ---- build ------------------------------------------------------------------------------------

function Run([string]$Exe, [string[]]$Arguments) {
    & $Exe @Arguments
    if ($LASTEXITCODE -ne 0) { Die "$Exe $($Arguments -join ' ') failed (exit $LASTEXITCODE)" }
}

if ($Python -eq "") {
    if (Get-Command py -ErrorAction SilentlyContinue) { $Python = (& py -3 -c "import sys; print(sys.executable)").Trim() }
    elseif (Get-Command python -ErrorAction SilentlyContinue) { $Python = "python" }
    else { Die "no Python interpreter found (give -Python)" }
}
$PyVersion = (& $Python -c "import sys; print('%d.%d' % sys.version_info[:2])").Trim()
if ($LASTEXITCODE -ne 0) { Die "cannot run Python '$Python'" }
& $Python -c "import sys; sys.exit(0 if sys.version_info >= (3, 9) else 1)"
if ($LASTEXITCODE -ne 0) { Die "Python >= 3.9 needed, $Python is $PyVersion" }
$Cargo = if ($env:CARGO) { $env:CARGO } else { "cargo" }
if (-not (Get-Command $Cargo -ErrorAction SilentlyContinue)) { Die "cargo not found (install Rust: rustup)" }
$Target = if ($env:CARGO_TARGET_DIR) { $env:CARGO_TARGET_DIR } else { Join-Path $Root "target" }

Note "building the CLI (profile $BuildProfile)"
Push-Location $Root
try { Run $Cargo @("build", "--quiet", "--locked", "--profile", $BuildProfile, "-p", "robomach-postproc", "--bin", "robomach") }
finally { Pop-Location }
$CliBuilt = Join-Path $Target "$ProfileDir\robomach.exe"
if (-not (Test-Path -LiteralPath $CliBuilt)) { Die "the build did not produce $CliBuilt" }

$Maturin = if ($env:MATURIN) { $env:MATURIN } else { "" }
if ($Maturin -eq "") {
    if (Get-Command maturin -ErrorAction SilentlyContinue) { $Maturin = "maturin" }
    else {
        $BuildVenv = Join-Path $Target "installer-venv"
        $Maturin = Join-Path $BuildVenv "Scripts\maturin.exe"
        if (-not (Test-Path -LiteralPath $Maturin)) {
            Note "installing maturin into $BuildVenv (build tool only)"
            Run $Python @("-m", "venv", $BuildVenv)
            Run (Join-Path $BuildVenv "Scripts\python.exe") @("-m", "pip", "install", "--quiet", "maturin>=1.9.4,<2")
        }
    }
}
Note "building the wheel (profile $BuildProfile)"
$WheelOut = Join-Path $Target "wheels\installer-$BuildProfile"
if (Test-Path -LiteralPath $WheelOut) { Remove-Item -LiteralPath $WheelOut -Recurse -Force }
Push-Location $Root
try { Run $Maturin @("build", "--quiet", "--strip", "--profile", $BuildProfile, "--manifest-path", "plugin\Cargo.toml", "--interpreter", $Python, "--out", $WheelOut) }
finally { Pop-Location }
$Wheel = @(Get-ChildItem -LiteralPath $WheelOut -Filter "robomach-*.whl")
if ($Wheel.Count -eq 0) { Die "maturin did not produce a wheel in $WheelOut" }
$Wheel = $Wheel[0].FullName

$hashScript = @'
import hashlib, sys, zipfile
h = hashlib.sha256()
with zipfile.ZipFile(sys.argv[1]) as z:
    for name in sorted(z.namelist()):
        if ".dist-info/sboms/" in name or name.endswith(".dist-info/RECORD"):
            continue
        h.update(name.encode() + b"\0" + z.read(name) + b"\0")
print(h.hexdigest())
'@
$WheelHash = (& $Python -c $hashScript $Wheel).Trim()
# The SprutCAM X hook (see installer\sprutcam\README.md): what -Sprutcam copies.
$SprutcamFiles = @((Join-Path $Root "installer\sprutcam\RobomachPostRunner.cs"), (Join-Path $Root "installer\sprutcam\README.md"))
$AdapterFiles = @((Join-Path $Root "plugin\adapters\robodk\Robomach_Optimizing.py")) + $SprutcamFiles
$AdaptersHash = (($AdapterFiles | ForEach-Object { FileSha $_ }) -join "")
$Artifacts = "cli=$(FileSha $CliBuilt) wheel=$WheelHash adapters=$AdaptersHash"
$Options = "prefix=$Prefix venv=$Venv robodk-posts=$RobodkPosts sprutcam=$Sprutcam python=$PyVersion"

# ---- already installed? -----------------------------------------------------------------------

function Test-ManifestCurrent {
    $lines = Get-Content -LiteralPath $Manifest -Encoding UTF8
    if (-not ($lines -contains "artifacts $Artifacts")) { return $false }
    if (-not ($lines -contains "options $Options")) { return $false }
    foreach ($line in $lines) {
        $parts = $line.Split(" ", 3)
        if ($parts.Count -lt 3 -or $parts[0] -ne "file") { continue }
        if (-not (Test-Path -LiteralPath $parts[2] -PathType Leaf)) { return $false }
        if ($parts[1] -ne "-" -and (FileSha $parts[2]) -ne $parts[1]) { return $false }
    }
    return $true
}

if (Test-Path -LiteralPath $Manifest -PathType Leaf) {
    if (Test-ManifestCurrent) { Note "robomach is installed and up to date in $Dest (nothing changed)"; exit 0 }
    Note "replacing the previous install listed in $Manifest"
    Uninstall-Manifest $Manifest
}

# ---- install ----------------------------------------------------------------------------------

$Roots = @($Dest)
if ($RobodkPosts -ne "") { $Roots += $RobodkPosts }
if ($Sprutcam -ne "") { $Roots += $Sprutcam }
$Roots += (Split-Path -Parent $Manifest)

function Get-Snapshot {
    $entries = @{}
    foreach ($r in $Roots) {
        if (Test-Path -LiteralPath $r -PathType Container) {
            $entries["d|$r"] = "d"
            foreach ($item in Get-ChildItem -LiteralPath $r -Recurse -Force) {
                if ($item.PSIsContainer) { $entries["d|$($item.FullName)"] = "d" }
                else { $entries["f|$($item.FullName)"] = "$($item.Length) $($item.LastWriteTimeUtc.Ticks)" }
            }
        }
        $a = $r
        while ($true) {
            $parent = Split-Path -Parent $a
            if ([string]::IsNullOrEmpty($parent) -or $parent -eq $a) { break }
            $a = $parent
            if (Test-Path -LiteralPath $a -PathType Container) { $entries["d|$a"] = "d" }
        }
    }
    return $entries
}

$Before = Get-Snapshot

if ($RobodkPosts -ne "" -and (Test-Path -LiteralPath (Join-Path $RobodkPosts "Robomach_Optimizing.py"))) {
    Die "$(Join-Path $RobodkPosts 'Robomach_Optimizing.py') exists and is not listed in a robomach manifest; move it away first"
}
if ($Sprutcam -ne "") {
    foreach ($f in $SprutcamFiles) {
        $name = Split-Path -Leaf $f
        if (Test-Path -LiteralPath (Join-Path $Sprutcam $name)) { Die "$(Join-Path $Sprutcam $name) exists and is not listed in a robomach manifest; move it away first" }
    }
}

if ($Venv -ne "") {
    $VPy = Join-Path $Venv "Scripts\python.exe"
    if (-not (Test-Path -LiteralPath $VPy)) { Note "creating the virtual environment $Venv"; Run $Python @("-m", "venv", $Venv) }
    Run $VPy @("-m", "pip", "install", "--quiet", "--no-input", "--disable-pip-version-check", $Wheel)
    $Site = (& $VPy -c "import sysconfig; print(sysconfig.get_paths()['platlib'])").Trim()
    $Bin = Join-Path $Venv "Scripts"
} else {
    New-Item -ItemType Directory -Force -Path $Prefix | Out-Null
    Run $Python @("-m", "pip", "install", "--quiet", "--no-input", "--disable-pip-version-check", "--no-warn-script-location", "--ignore-installed", "--prefix", $Prefix, $Wheel)
    $Site = (& $Python -c "import sys, sysconfig; p = sys.argv[1]; print(sysconfig.get_paths(vars={'base': p, 'platbase': p})['platlib'])" $Prefix).Trim()
    $Bin = Join-Path $Prefix "bin"
}
New-Item -ItemType Directory -Force -Path $Bin | Out-Null
Copy-Item -LiteralPath $CliBuilt -Destination (Join-Path $Bin "robomach.exe") -Force

if ($RobodkPosts -ne "") {
    New-Item -ItemType Directory -Force -Path $RobodkPosts | Out-Null
    $text = [System.IO.File]::ReadAllText((Join-Path $Root "plugin\adapters\robodk\Robomach_Optimizing.py"))
    $text = $text.Replace("@ROBOMACH_SITE_PACKAGES@", $Site)
    [System.IO.File]::WriteAllText((Join-Path $RobodkPosts "Robomach_Optimizing.py"), $text, (New-Object System.Text.UTF8Encoding($false)))
}
if ($Sprutcam -ne "") {
    New-Item -ItemType Directory -Force -Path $Sprutcam | Out-Null
    foreach ($f in $SprutcamFiles) { Copy-Item -LiteralPath $f -Destination $Sprutcam }
}
New-Item -ItemType Directory -Force -Path (Split-Path -Parent $Manifest) | Out-Null

$After = Get-Snapshot

# ---- manifest -----------------------------------------------------------------------------------

$out = New-Object System.Collections.Generic.List[string]
$out.Add("# robomach install manifest (installer/install.ps1): -Uninstall removes the files (if unchanged) and then the directories (if empty) listed here.")
$out.Add("version 1")
$out.Add("options $Options")
$out.Add("artifacts $Artifacts")
foreach ($key in ($After.Keys | Sort-Object)) {
    $kind, $path = $key.Split("|", 2)
    if ($kind -eq "f" -and -not $Before.ContainsKey($key) -and $path -ne $Manifest) { $out.Add("file $(FileSha $path) $path") }
}
foreach ($key in ($After.Keys | Sort-Object)) {
    $kind, $path = $key.Split("|", 2)
    if ($kind -eq "d" -and -not $Before.ContainsKey($key)) { $out.Add("dir - $path") }
}
foreach ($key in ($Before.Keys | Sort-Object)) {
    $kind, $path = $key.Split("|", 2)
    if ($kind -eq "f" -and $After.ContainsKey($key) -and $After[$key] -ne $Before[$key]) { $out.Add("modified - $path") }
}
[System.IO.File]::WriteAllLines("$Manifest.tmp", $out, (New-Object System.Text.UTF8Encoding($false)))
Move-Item -LiteralPath "$Manifest.tmp" -Destination $Manifest -Force

$nFiles = @($out | Where-Object { $_.StartsWith("file ") }).Count
Note "installed robomach into $Dest ($nFiles files; manifest $Manifest)"
Note "CLI: $(Join-Path $Bin 'robomach.exe')"
if ($Prefix -ne "") { Note "Python: set PYTHONPATH=$Site, then: $Python -c `"import robomach`"" } else { Note "Python: $(Join-Path $Venv 'Scripts\python.exe') -c `"import robomach`"" }
if ($RobodkPosts -ne "") { Note "RoboDK post: $(Join-Path $RobodkPosts 'Robomach_Optimizing.py') (set VENDOR_POST in it)" }
