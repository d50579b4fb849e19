<!-- Scene parameters the way Mitsuba scenes use them: `mitsuba -D spp=64 -D res=512 params_spp_res.xml`.
     $res has no default (a run without -D res=... stops with one line naming it); $spp and
     $radius have <default>s. Written for shadowcheck (issue 15 corpus). -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="radius" value="0.6"/>

    <integrator type="path">
        <integer name="max_depth" value="8"/>
    </integrator>

    <sensor type="perspective" id="camera">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="4.5, 4, 5.5" target="0, 0.4, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="120"/>
            <rfilter type="gaussian"/>
        </film>
    </sensor>

    <emitter type="spot" id="spot">
        <transform name="to_world">
            <lookat origin="-3, 5, 2.5" target="0, 0, 0" up="0, 0, 1"/>
        </transform>
        <float name="cutoff_angle" value="35"/>
    </emitter>

    <shape type="rectangle" id="ground">
        <transform name="to_world">
            <scale value="4"/>
            <rotate x="1" angle="-90"/>
        </transform>
    </shape>

    <shape type="sphere" id="ball">
        <point name="center" x="0.3" y="$radius" z="0.2"/>
        <float name="radius" value="$radius"/>
    </shape>
</scene>
